"""Simulated walker sessions: the subject's motion, its ground truth, and (elsewhere) the bag.

Motion: :func:`generate_motion` (parametric gait or a recorded C3D/BVH motion) returns a
:class:`Motion` with walker-frame keypoints, the walker's path, the true events and cycles.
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
from gaitlab.simulate.scenario import IMPAIRMENTS, PATHS, Scenario
from gaitlab.simulate.truth import (
    CYCLE_COLUMNS,
    read_cycles_csv,
    read_events_csv,
    write_truth_tables,
)

__all__ = [
    "CYCLE_COLUMNS",
    "IMPAIRMENTS",
    "PATHS",
    "Anthropometry",
    "Motion",
    "Scenario",
    "anthropometry",
    "generate_motion",
    "handle_positions_walker_m",
    "model_cadence_steps_per_min",
    "model_stance_fraction",
    "model_step_length_m",
    "read_cycles_csv",
    "read_events_csv",
    "write_truth_tables",
]
