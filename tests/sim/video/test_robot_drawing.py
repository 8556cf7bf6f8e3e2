"""The robot drawn with OpenCV covers the pixels pybullet renders it on, and the scene in front hides it."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from megapick.errors import MegapickError
from megapick.model.catalog import CATALOG
from megapick.model.scenario import CameraSpec
from megapick.sim.block_bodies import spawn_block
from megapick.sim.cell import Cell
from megapick.sim.video.robot_drawing import RobotPainter, robot_facets
from perception.camera import CameraModel

REACHING = np.array([-0.1, -1.2, -1.9, -1.63, -1.57, 3.0])  # the tool low over the table


@pytest.fixture(scope="module")
def cell():
    c = Cell(camera=CameraSpec(renderer="tiny"))
    yield c
    c.close()


@pytest.mark.parametrize("q", [None, REACHING], ids=["home", "reaching"])
def test_the_drawing_covers_the_robot_as_pybullet_renders_it(cell: Cell, q) -> None:
    if q is not None:
        cell.reset_arm(q)
    camera = cell.overview_camera(640, 368)
    _, _, segmentation = camera.render()
    painter = RobotPainter(robot_facets(cell.client, cell.robot), camera.model)
    image = np.zeros((368, 640, 3), dtype=np.uint8)
    painter.paint(image, np.full((368, 640), np.inf, dtype=np.float32), painter.link_poses(cell.client, cell.robot))
    drawn = image.max(axis=2) > 0
    rendered = segmentation == cell.robot
    assert rendered.sum() > 2000
    assert (drawn & rendered).sum() / (drawn | rendered).sum() > 0.9


def test_the_scene_hides_the_robot_where_it_is_nearer(cell: Cell) -> None:
    cell.reset_arm(REACHING)
    camera = cell.overview_camera(640, 368)
    painter = RobotPainter(robot_facets(cell.client, cell.robot), camera.model)
    poses = painter.link_poses(cell.client, cell.robot)
    free = np.zeros((368, 640, 3), dtype=np.uint8)
    painter.paint(free, np.full((368, 640), np.inf, dtype=np.float32), poses)
    near = np.full((368, 640), np.inf, dtype=np.float32)
    near[:, :320] = 0.2  # something 0.2 m from the camera over the left half
    hidden = np.zeros((368, 640, 3), dtype=np.uint8)
    region = painter.paint(hidden, near, poses)
    assert region[0] < 320 < region[2]  # the robot spans both halves
    assert hidden[:, :318].max() < 8  # the left half keeps the scene (black), rims included
    assert np.array_equal(hidden[:, 322:], free[:, 322:])


INERTIA = '<mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/>'
TWO_LINKS = f"""<robot name="two">
  <link name="base">
    <inertial><origin xyz="0.1 0 0"/>{INERTIA}</inertial>
    <visual><origin xyz="0 0.2 0"/><geometry><box size="0.1 0.1 0.1"/></geometry></visual>
  </link>
  <link name="arm">
    <inertial><origin xyz="0 0 0.3"/>{INERTIA}</inertial>
    <visual><origin xyz="0 0 0.1"/><geometry><cylinder radius="0.02" length="0.2"/></geometry></visual>
  </link>
  <joint name="j" type="revolute"><parent link="base"/><child link="arm"/><origin xyz="0 0 1"/>
    <axis xyz="1 0 0"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
</robot>"""


def test_the_facets_sit_where_the_urdf_puts_the_visuals(tmp_path) -> None:
    """Visual origins are relative to the links' URDF frames, not to their inertial frames (offset here)."""
    urdf = tmp_path / "two.urdf"
    urdf.write_text(TWO_LINKS)
    client = p.connect(p.DIRECT)
    try:
        body = p.loadURDF(str(urdf), useFixedBase=True, physicsClientId=client)
        p.resetJointState(body, 0, np.pi / 2, physicsClientId=client)  # the arm turned to point along -y
        facets = robot_facets(client, body)
        painter = RobotPainter(facets, CameraModel.from_fov(64, 48, 1.0, np.eye(4)))
        poses = painter.link_poses(client, body)
        centres = {}
        for slot, link in enumerate(facets.links):
            local = facets.vertices[facets.vertex_link == slot]
            centres[link] = (local @ poses[slot, :3, :3].T + poses[slot, :3, 3]).mean(axis=0)
    finally:
        p.disconnect(physicsClientId=client)
    np.testing.assert_allclose(centres[-1], [0.0, 0.2, 0.0], atol=1e-6)
    np.testing.assert_allclose(centres[0], [0.0, -0.1, 1.0], atol=1e-6)


def test_only_boxes_and_cylinders_are_drawn(cell: Cell) -> None:
    cls = CATALOG["X1-Y2-Z2"]
    body = spawn_block(cell.client, cls, np.array([0.3, 0.5, 0.9]), np.eye(3))
    try:
        with pytest.raises(MegapickError, match="boxes and cylinders"):
            robot_facets(cell.client, body)
    finally:
        p.removeBody(body, physicsClientId=cell.client)
