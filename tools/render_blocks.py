"""Render the 11 procedural Megablock classes with pybullet's TinyRenderer into a PNG (a visual check).

Usage: python tools/render_blocks.py [--out blocks.png] [--width 1600] [--height 900] [--below]

``--below`` adds a second row of blocks upside down, to show the hollow undersides (no physics is stepped).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pybullet as p

from megapick.model.catalog import CATALOG, block_pose
from megapick.sim.block_bodies import spawn_block


def render(out: Path, width: int, height: int, below: bool) -> Path:
    client = p.connect(p.DIRECT)
    try:
        ground = p.createCollisionShape(p.GEOM_BOX, halfExtents=[0.5, 0.3, 0.01], physicsClientId=client)
        gvis = p.createVisualShape(
            p.GEOM_BOX, halfExtents=[0.5, 0.3, 0.01], rgbaColor=[0.55, 0.55, 0.58, 1], physicsClientId=client
        )
        p.createMultiBody(0, ground, gvis, basePosition=[0, 0, -0.01], physicsClientId=client)
        x = -0.40
        for cls in CATALOG.values():
            pos, R = block_pose(cls, x + cls.size[0] / 2, 0.0, 0.0, surface_z=0.0)
            spawn_block(client, cls, pos, R)
            if below:
                flip = np.diag([1.0, -1.0, -1.0])  # upside down (shown even where that pose is not stable)
                spawn_block(client, cls, [x + cls.size[0] / 2, -0.14, cls.size[2]], flip)
            x += cls.size[0] + 0.03
        target = [0.0, -0.06, 0.02]
        view = p.computeViewMatrixFromYawPitchRoll(target, 0.75, yaw=25, pitch=-35, roll=0, upAxisIndex=2)
        proj = p.computeProjectionMatrixFOV(fov=45, aspect=width / height, nearVal=0.05, farVal=3.0)
        _, _, rgba, _, _ = p.getCameraImage(
            width,
            height,
            view,
            proj,
            renderer=p.ER_TINY_RENDERER,
            lightDirection=[math.cos(1.0), math.sin(1.0), 2.0],
            shadow=1,
            physicsClientId=client,
        )
    finally:
        p.disconnect(client)
    img = np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3]
    iio.imwrite(out, img)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("blocks.png"))
    ap.add_argument("--width", type=int, default=1600)
    ap.add_argument("--height", type=int, default=900)
    ap.add_argument("--below", action="store_true", help="also show each block upside down")
    a = ap.parse_args()
    print(render(a.out, a.width, a.height, a.below))


if __name__ == "__main__":
    main()
