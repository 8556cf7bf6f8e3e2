"""MotionBenchMaker loader: the UR5 suite and a small solved subset, a generated suite of another robot, and
the suite folders it refuses."""

from __future__ import annotations

import shutil
import tarfile
from pathlib import Path

import numpy as np
import pytest

from planning.collision import CollisionChecker
from planning.errors import PlanningError
from planning.mbm import ARM_JOINTS, SCENES, SUITE_FILE, MBMSuite, quaternion_xyzw_to_matrix
from planning.registry import make_planner
from tests.planning import mbm_suite_maker as maker
from tests.planning.mbm_suite_maker import GeneratedProblem, write_panda_suite


def test_quaternion_convention_is_xyzw() -> None:
    # 90 degrees about z as (x, y, z, w)
    R = quaternion_xyzw_to_matrix(np.array([0.0, 0.0, np.sin(np.pi / 4), np.cos(np.pi / 4)]))
    np.testing.assert_allclose(R @ np.array([1.0, 0.0, 0.0]), [0.0, 1.0, 0.0], atol=1e-12)


def test_loader_reads_every_scene(mbm_suite) -> None:
    suite = MBMSuite(mbm_suite)
    probs = suite.problems(per_scene=2)
    assert [p.scene for p in probs] == [s for s in SCENES for _ in range(2)]
    for p in probs:
        assert len(p.world) > 0 and p.start.shape == (6,) and p.goal.shape == (6,)
    assert not str(suite.extracted()).startswith(str(mbm_suite.parents[1] / "main"))


@pytest.mark.slow
def test_small_subset_solves_and_rechecks(mbm_suite) -> None:
    suite = MBMSuite(mbm_suite)
    robot = suite.robot()
    solved = 0
    probs = suite.problems(per_scene=2)
    for p in probs:
        ck = CollisionChecker(robot, p.world)
        assert ck.is_valid(p.start) and ck.is_valid(p.goal), p.name
        res = make_planner("rrtconnect", robot, ck, time_limit=5.0, resolution=0.05, seed=0).plan(p.start, p.goal)
        if res.ok:
            solved += 1
            assert ck.check_path(res.path, 0.01).ok, p.name
    assert solved >= len(probs) - 2  # the cage is hard; the rest must solve


def test_the_ur5_suite_names_its_robot(mbm_suite) -> None:
    suite = MBMSuite(mbm_suite)
    assert suite.robot_name == "ur5" and suite.urdf == mbm_suite / "ur5.urdf" and suite.srdf == mbm_suite / "ur5.srdf"
    assert suite.scenes == SCENES and suite.joint_names == ARM_JOINTS
    assert suite.group == "manipulator" and suite.tool_frame == "ee_link"  # the tip of the SRDF group's <chain>


# --- a generated suite of another robot: the Franka Panda of example-robot-data ---------------------------


@pytest.fixture(scope="module")
def panda_suite(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[GeneratedProblem]]:
    folder = tmp_path_factory.mktemp("mbm") / "panda"
    return folder, write_panda_suite(folder)


def _copy_suite(source: Path, target: Path) -> Path:
    shutil.copytree(source, target)
    return target


def test_a_panda_suite_names_its_robot_joints_and_tool_frame(panda_suite, tmp_path: Path) -> None:
    folder, _ = panda_suite
    suite = MBMSuite(folder, cache_dir=tmp_path)
    assert suite.robot_name == maker.ROBOT and suite.urdf == folder / "panda.urdf"
    assert suite.joint_names == maker.ARM  # the start state's fingers are not planned
    assert suite.group == maker.GROUP and suite.tool_frame == maker.TOOL_FRAME
    assert suite.scenes == ("table_pick", "box_wall")  # the MBM scene first, then the others by name
    robot = suite.robot()
    assert robot.n == 7 and robot.joint_names == list(maker.ARM) and robot.tool_frame == maker.TOOL_FRAME
    assert sorted(robot.locked_values) == sorted(maker.FINGERS)


def test_a_panda_suite_loads_what_was_written(panda_suite, tmp_path: Path) -> None:
    folder, written = panda_suite
    suite = MBMSuite(folder, cache_dir=tmp_path)
    problems = suite.problems()
    by_name = {f"{w.scene}/{w.index:04d}": w for w in written}
    assert [p.name for p in problems] == [f"{s}/{i:04d}" for s in suite.scenes for i in (1, 2)]
    for p in problems:
        w = by_name[p.name]
        assert p.start.shape == (7,) and p.goal.shape == (7,)
        np.testing.assert_array_equal(p.start, w.start)
        np.testing.assert_array_equal(p.goal, w.goal)
        assert p.acm_pairs == (maker.ACM_PAIR,)
        assert [o.name for o in p.world.objects()] == [b.name for b in w.boxes]
        for obj, box in zip(p.world.objects(), w.boxes, strict=True):
            assert obj.kind == "box" and obj.size == pytest.approx(box.size)
            np.testing.assert_allclose(obj.pose, box.pose(), atol=1e-12)
    assert [p.name for p in suite.problems(scenes=["box_wall"], per_scene=1)] == ["box_wall/0001"]
    with pytest.raises(PlanningError, match=r"unknown MBM scene\(s\) \['cage'\]"):
        suite.problems(scenes=["cage"])


def test_a_panda_problem_blocked_by_the_wall_solves(panda_suite, tmp_path: Path) -> None:
    folder, _ = panda_suite
    suite = MBMSuite(folder, cache_dir=tmp_path)
    robot = suite.robot()
    blocked = []
    for p in suite.problems(scenes=["box_wall"]):
        ck = CollisionChecker(robot, p.world)
        assert ck.is_valid(p.start) and ck.is_valid(p.goal), p.name
        if not ck.check_path(np.vstack([p.start, p.goal]), 0.01).ok:
            blocked.append((p, ck))
    assert blocked, "no generated problem needs to go around the wall"
    p, ck = blocked[0]
    res = make_planner("rrtconnect", robot, ck, time_limit=5.0, resolution=0.05, seed=0).plan(p.start, p.goal)
    assert res.ok, res.reason
    np.testing.assert_allclose(res.path[0], p.start, atol=1e-9)
    np.testing.assert_allclose(res.path[-1], p.goal, atol=1e-9)
    assert ck.check_path(res.path, 0.01).ok, p.name


def test_a_suite_file_names_what_inference_would_not(panda_suite, tmp_path: Path) -> None:
    folder = _copy_suite(panda_suite[0], tmp_path / "renamed")
    (folder / "panda.urdf").rename(folder / "franka.urdf")
    (folder / "panda.srdf").rename(folder / "franka.srdf")
    (folder / SUITE_FILE).write_text(
        "robot: panda\nurdf: franka.urdf\nsrdf: franka.srdf\ntool_frame: panda_link8\n"
        "joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6, panda_joint7]\n"
        "scenes: [box_wall]\n"
    )
    suite = MBMSuite(folder, cache_dir=tmp_path / "cache")
    assert suite.urdf == folder / "franka.urdf" and suite.tool_frame == "panda_link8"
    assert suite.scenes == ("box_wall",) and len(suite.problems()) == 2
    assert suite.robot().tool_frame == "panda_link8"


def test_a_suite_file_with_an_unknown_key_fails(panda_suite, tmp_path: Path) -> None:
    folder = _copy_suite(panda_suite[0], tmp_path / "typo")
    (folder / SUITE_FILE).write_text("robot: panda\ntool_fame: panda_link8\n")
    with pytest.raises(PlanningError, match=r"unknown key\(s\) \['tool_fame'\]"):
        MBMSuite(folder)


def test_a_suite_folder_of_two_robots_fails(panda_suite, tmp_path: Path) -> None:
    folder = _copy_suite(panda_suite[0], tmp_path / "two")
    shutil.copyfile(folder / "panda.urdf", folder / "panda_copy.urdf")
    shutil.copyfile(folder / "panda.srdf", folder / "panda_copy.srdf")
    with pytest.raises(PlanningError, match=r"several robots \['panda', 'panda_copy'\].*suite\.yaml"):
        MBMSuite(folder)


def test_a_suite_folder_without_srdf_fails(panda_suite, tmp_path: Path) -> None:
    folder = _copy_suite(panda_suite[0], tmp_path / "no_srdf")
    (folder / "panda.srdf").unlink()
    with pytest.raises(PlanningError, match=r"no SRDF file \(URDFs here: \['panda.urdf'\]\)"):
        MBMSuite(folder)
    (folder / SUITE_FILE).write_text("robot: panda\n")
    with pytest.raises(PlanningError, match="MBM suite file missing: .*panda.srdf"):
        MBMSuite(folder)


def test_an_archive_with_another_robots_problems_fails(panda_suite, tmp_path: Path) -> None:
    folder = _copy_suite(panda_suite[0], tmp_path / "mixed")
    with tarfile.open(folder / "problems.tar.bz2") as tar:
        tar.extractall(tmp_path / "unpacked", filter="data")
    problems = tmp_path / "unpacked" / "problems"
    shutil.copytree(problems / "box_wall_panda", problems / "box_ur5")
    maker.pack_problems(problems, folder / "problems.tar.bz2")
    suite = MBMSuite(folder, cache_dir=tmp_path / "cache")
    with pytest.raises(PlanningError, match=r"\['box_ur5'\] are not scenes of robot 'panda'"):
        suite.problems()


def test_a_tool_frame_the_srdf_leaves_open_fails(panda_suite, tmp_path: Path) -> None:
    folder = _copy_suite(panda_suite[0], tmp_path / "two_effectors")
    srdf = folder / "panda.srdf"
    srdf.write_text(
        srdf.read_text().replace(
            "</robot>", '<end_effector name="flange" parent_link="panda_link8" group="arm"/>\n</robot>'
        )
    )
    suite = MBMSuite(folder, cache_dir=tmp_path / "cache")
    with pytest.raises(PlanningError, match=r"end effectors on links \['panda_hand_tcp', 'panda_link8'\]"):
        suite.robot()


def test_a_suite_file_that_drops_a_goal_joint_fails(panda_suite, tmp_path: Path) -> None:
    folder = _copy_suite(panda_suite[0], tmp_path / "six")
    (folder / SUITE_FILE).write_text(f"robot: panda\njoints: {list(maker.ARM[:6])}\n")
    suite = MBMSuite(folder, cache_dir=tmp_path / "cache")
    assert suite.joint_names == maker.ARM[:6]
    with pytest.raises(PlanningError, match=r"goal constraints on joint\(s\) \['panda_joint7'\] that are not planned"):
        suite.problems()
