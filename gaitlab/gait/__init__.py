"""Gait metrics: events, cycles, spatio-temporal parameters, joint angles, session summary.

Public names::

    compute_gait(table, *, odometry=None, event_method="zeni", ...) -> GaitResult
    metrics_from_c3d(path, ...) -> (GaitResult, MocapTrial)
    GaitResult(.events, .cycles, .curves, .cycle_curves, .summary, .warnings).write(folder)
"""

from gaitlab.gait.api import GaitResult, compute_gait, metrics_from_c3d, read_trajectories
from gaitlab.gait.cycles import CYCLE_COLUMNS, ValidityOptions
from gaitlab.gait.events import EVENT_METHODS, EventOptions
from gaitlab.gait.kinematics import ANGLE_VARIABLES

__all__ = [
    "ANGLE_VARIABLES",
    "CYCLE_COLUMNS",
    "EVENT_METHODS",
    "EventOptions",
    "GaitResult",
    "ValidityOptions",
    "compute_gait",
    "metrics_from_c3d",
    "read_trajectories",
]
