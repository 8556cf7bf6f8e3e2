"""The collision model: which pairs are checked, and how geometries are indexed."""

from __future__ import annotations

import numpy as np
import pytest

from planning.collision import AttachedShape, CollisionWorld
from planning.collision.model import Attachment, CollisionModel, build_collision_model
from planning.robot import RobotModel


def _robot_owners(robot: RobotModel) -> list[str]:
    return [robot.model.frames[g.parentFrame].name for g in robot.geom_model.geometryObjects]


def _held(robot: RobotModel, allowed: set[str]) -> dict[str, Attachment]:
    pose = np.eye(4)
    pose[2, 3] = 0.05  # 5 cm along the tool's z
    box = AttachedShape(kind="box", size=(0.03, 0.03, 0.1), pose=pose)
    return {"held": Attachment(shapes=[box], frame_id=robot.tool_frame_id, allowed_links=allowed)}


def _build(robot: RobotModel, world: CollisionWorld, **kwargs) -> CollisionModel:
    args = {"attachments": {}, "allowed": set(), "disabled": {frozenset(p) for p in robot.srdf.disabled_pairs}}
    args.update(kwargs)
    return build_collision_model(robot, world, robot_owners=_robot_owners(robot), **args)


def _owner_pairs(model: CollisionModel) -> set[frozenset[str]]:
    return {frozenset((model.owners[i], model.owners[j])) for i, j in model.pairs}


def test_geometries_are_robot_then_world_then_attached(robot: RobotModel, world: CollisionWorld) -> None:
    model = _build(robot, world, attachments=_held(robot, {"left_finger"}))
    nr = len(robot.geom_model.geometryObjects)
    assert model.kinds == ["robot"] * nr + ["world"] * 4 + ["attached"]
    assert model.owners[nr:] == ["table", "block", "post", "ball", "held"]
    assert model.shapes[:nr] == [None] * nr
    assert model.shapes[nr].kind == "box" and model.shapes[nr].size == (1.2, 0.8, 0.05)
    assert model.shapes[nr + 2].kind == "cylinder" and model.shapes[-1].kind == "box"
    assert len(model.geometry.geometryObjects) == len(model.owners)
    assert [(p.first, p.second) for p in model.geometry.collisionPairs] == model.pairs
    # the robot's own geometry model is left as it was
    assert len(robot.geom_model.geometryObjects) == nr


def test_pair_rules(robot: RobotModel, world: CollisionWorld) -> None:
    model = _build(robot, world, attachments=_held(robot, {"left_finger"}))
    joints = [g.parentJoint for g in model.geometry.geometryObjects]
    disabled = {frozenset(p) for p in robot.srdf.disabled_pairs}
    for (i, j), wp in zip(model.pairs, model.world_pair, strict=True):
        assert i < j
        ki, kj = model.kinds[i], model.kinds[j]
        assert (ki, kj) != ("world", "world")
        assert model.owners[i] != model.owners[j]
        assert wp == ("world" in (ki, kj))
        if ki == kj == "robot":
            assert joints[i] != joints[j]
            assert frozenset((model.owners[i], model.owners[j])) not in disabled
    owners = _owner_pairs(model)
    assert frozenset(("held", "left_finger")) not in owners  # allowed to touch
    assert frozenset(("held", "right_finger")) in owners
    assert frozenset(("held", "table")) in owners
    # every robot geometry meets every obstacle, the robot base included (both on the universe joint)
    assert frozenset(("base_link", "table")) in owners
    assert frozenset(("base_link", "shoulder_link")) not in owners  # disabled by the SRDF


def test_allowed_pairs_are_left_out(robot: RobotModel, world: CollisionWorld) -> None:
    full = _build(robot, world)
    fewer = _build(robot, world, allowed={frozenset(("table", "wrist_3_link"))})
    gone = _owner_pairs(full) - _owner_pairs(fewer)
    assert gone == {frozenset(("table", "wrist_3_link"))}
    assert np.count_nonzero(fewer.world_pair) < np.count_nonzero(full.world_pair)


@pytest.mark.parametrize("allowed", [set(), {"left_finger", "right_finger", "gripper_base"}])
def test_held_object_pairs_follow_its_allowed_links(robot: RobotModel, allowed: set[str]) -> None:
    model = _build(robot, CollisionWorld(), attachments=_held(robot, allowed))
    touched = {o for p in _owner_pairs(model) if "held" in p for o in p} - {"held"}
    links = set(_robot_owners(robot))
    assert touched == links - allowed
