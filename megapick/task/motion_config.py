"""Settings of the pick-and-place motion, shared by the planning scene, the timing and both strategies."""

from __future__ import annotations

from dataclasses import dataclass, field

from planning.trajopt import TrajOptConfig


@dataclass(frozen=True)
class MotionConfig:
    """Settings of the pick-and-place motion.

    Attributes:
        cartesian_step: tool step of the straight segments (m).
        sigma_min_margin: smallest ``sigma_min`` at the grasp, place and above poses and along free moves.
        line_sigma_margin: smallest ``sigma_min`` along the straight descents and lifts: their ends keep
            ``sigma_min_margin``; in between, near a stretched elbow at a far target, a lower value is harmless
            since the joint path is timed in joint space.
        line_tolerance: when the IK cannot follow a straight line (near the reach limit), a joint interpolation
            whose tool stays within this distance of the line (m) replaces it.
        block_padding: the other blocks' bounding boxes are grown by this on every side in the planning world (m).
        static_padding: the ledge and the wall are grown by this on every side in the planning world (m): the arm
            tracks its trajectory within ~1 mm, and a path planned to graze the wall touched it (assignment 2,
            seed 14). The table is not padded: the fingertips stop 3 mm above it at a grasp.
        check_resolution: joint-space resolution of path and timed-trajectory re-checks (rad).
        certify_paths: the free moves' paths are proven collision-free between their waypoints
            (``PlannerConfig.certify``), and every timed segment as it is executed (its samples and the Hermite
            pieces between them), not only checked every ``check_resolution``.
        recheck_rate: rate at which timed trajectories are sampled for the re-check (Hz).
        target_keepout: blocks within this xy distance of the target are the stack below it, left out of the
            world for the place descent and the retreat (m).
        simplify_time: wall-clock safety cap of the simplification of an OMPL path (s); a cap that fires is logged
            (the plan then depends on the machine's load). The longest simplification of assignment 2 took 0.43 s
            on an idle core and went past 3 s with four runs and two busy loops on two cores.
        simplify_steps: simplification budget of an OMPL path: random shortcut attempts.
        planner_range: step length of the sampling planners (rad); None: OMPL's own (20 % of the joint space's
            extent). The free moves are planned at ``check_resolution`` with this range, not at the library's
            benchmark-tuned defaults.
        seed_free_speed: seed-linear tool speed of free moves (m/s).
        seed_near_speed: seed-linear tool speed near the blocks (m/s).
        seed_approach_height: seed-linear height of the poses above the grasp and the release (m); the seed
            approached a block at z 0.92 from z 1.1.
        blend: sampling planners time approach + descent, and lift + transfer + place, as one motion each
            (no stop above the block or the target); the pieces are split again at the junctions. Off by
            default: measured on assignment 2 it saved only ~0.2 s of motion per block for as much extra
            planning time (TOPP-RA must still slow down hard at the rounded corners).
        sampling_alternatives: (grasp, place) pairs tried in turn when the motion of the best one cannot be
            planned (sampling planners: each failure may cost a planning budget).
        seed_alternatives: the same for seed-linear (its failures are quick: a joint limit, a singularity).
        seed_wrist_margin: seed-linear prefers grasp/place yaws whose predicted wrist_3 angle stays this far
            inside the joint's limits (rad).
        corner_radius: blended corners are cut within this joint distance of the junction (rad); the cut
            pieces are collision-checked again.
        trajopt: settings of the trajectory optimiser of the planners that optimise their free moves
            (``trajopt``). Its own ``sigma_margin`` applies along the optimised moves (0.02 by default, the
            same as ``sigma_min_margin``'s default; set both to change the margin everywhere).
    """

    cartesian_step: float = 0.005
    sigma_min_margin: float = 0.02
    line_sigma_margin: float = 0.01
    line_tolerance: float = 0.002
    block_padding: float = 0.003
    static_padding: float = 0.01
    check_resolution: float = 0.01
    certify_paths: bool = True
    recheck_rate: float = 100.0
    target_keepout: float = 0.03
    simplify_time: float = 10.0
    simplify_steps: int = 200
    planner_range: float | None = None
    seed_free_speed: float = 0.3
    seed_near_speed: float = 0.1
    seed_approach_height: float = 0.18
    blend: bool = False
    sampling_alternatives: int = 4
    seed_alternatives: int = 4
    seed_wrist_margin: float = 0.35
    corner_radius: float = 0.2
    trajopt: TrajOptConfig = field(default_factory=TrajOptConfig)
