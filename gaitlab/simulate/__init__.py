"""Simulated walker sessions: the subject's motion, its ground truth, and (elsewhere) the bag.

Motion: :func:`generate_motion` (parametric gait or a recorded C3D/BVH motion) returns a
:class:`Motion` with walker-frame keypoints, the walker's path, the true events and cycles.

Session: :func:`simulate_session` renders the motion with both RGB-D cameras (bodies, scene,
sensor defects) into a ROS bag and writes the ground truth beside it; :func:`load_truth` reads
that truth back.
"""

from gaitlab.simulate.anthropometry import Anthropometry, anthropometry
from gaitlab.simulate.motion import (
    Motion,
    generate_motion,
    handle_positions_walker_m,
    model_cadence_steps_per_min,
    model_stance_fraction,
    model_step_length_m,
)
from gaitlab.simulate.recorded import recorded_motion
from gaitlab.simulate.scenario import IMPAIRMENTS, PATHS, Scenario
from gaitlab.simulate.session import (
    CAMERA_KEYPOINTS,
    START_STAMP_NS,
    SessionTruth,
    load_truth,
    plan_session,
    render_frame,
    simulate_session,
    truth_path,
)
from gaitlab.simulate.truth import (
    CYCLE_COLUMNS,
    read_cycles_csv,
    read_events_csv,
    write_truth_tables,
)

__all__ = [
    "CAMERA_KEYPOINTS",
    "CYCLE_COLUMNS",
    "IMPAIRMENTS",
    "PATHS",
    "START_STAMP_NS",
    "Anthropometry",
    "Motion",
    "Scenario",
    "SessionTruth",
    "anthropometry",
    "generate_motion",
    "handle_positions_walker_m",
    "load_truth",
    "model_cadence_steps_per_min",
    "model_stance_fraction",
    "model_step_length_m",
    "plan_session",
    "read_cycles_csv",
    "read_events_csv",
    "recorded_motion",
    "render_frame",
    "simulate_session",
    "truth_path",
    "write_truth_tables",
]
