"""The pybullet world, and the only layer that imports pybullet: the work cell (``cell``: table, ledge, wall,
robot, blocks), the gripper (``gripper``), block bodies (``block_bodies``), the simulated RGB-D camera
(``camera``) and run videos (``video``).

It builds on ``megapick.model``; the decision layer ``megapick.task`` never imports it.
"""
