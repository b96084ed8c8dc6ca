"""The exception family of gaitlab.

Every error a user can cause (a bad file, a bad parameter, a missing topic) is raised as one
of these, with a message that names the file, topic or parameter and says what was expected.
The CLI prints it as a single ``error: …`` line and exits non-zero; library errors underneath
are chained with ``raise … from err`` so the cause stays available to a debugger.
"""

from __future__ import annotations


class GaitlabError(Exception):
    """Base class of all errors that gaitlab reports to its users."""


class InputError(GaitlabError):
    """A parameter or a table is out of range, of the wrong shape or of an unknown value."""


class OutputError(GaitlabError):
    """An output path exists (without overwrite) or cannot be written."""


class BagError(GaitlabError):
    """A recording cannot be read: not a bag, truncated, missing topics, unknown encodings."""


class CalibrationError(GaitlabError):
    """Camera intrinsics or extrinsics are missing or inconsistent."""


class MotionFileError(GaitlabError):
    """A motion-capture file (C3D, BVH) cannot be read or lacks what the mapping needs."""


class ModelError(GaitlabError):
    """A model file is missing, unreadable, or does not carry gaitlab's ONNX contract."""


class DatasetError(GaitlabError):
    """A training or evaluation dataset folder is incomplete or inconsistent."""


class MetricsError(GaitlabError):
    """Gait metrics cannot be computed from the given trajectories (too few cycles, no motion)."""


class ReportError(GaitlabError):
    """A report cannot be built: missing or mismatched norms, unwritable output."""
