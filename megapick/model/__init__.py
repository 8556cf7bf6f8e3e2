"""What the world is, numpy only: the block classes (``catalog``) and their meshes (``block_mesh``), the work
cell's measured facts (``workcell``), scenario files (``scenario``), a block as perception reports it
(``detected_block``) and the one geometry module (``geometry``: rotations, poses, angles, footprints).

The lowest layer of megapick: it imports no other layer and never pybullet.
"""
