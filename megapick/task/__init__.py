"""Decisions, never pybullet: what to move next and where (``task_planner``), how to hold it (``grasps``:
candidates and their scoring), the motion of one pick and place (``motion``) and the named transfer planners
users choose from (``transfer_planners``).

It builds on ``megapick.model`` and the ``planning`` library; it never imports ``megapick.sim``.
"""
