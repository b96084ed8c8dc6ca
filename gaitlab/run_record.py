"""``run.json`` as its readers see it: one reader, typed fields, one policy for what is malformed.

``gaitlab analyze`` writes ``run.json`` (its fields: docs/contracts.md); the report, the video,
the batch runner and the evaluation read it back through :class:`RunRecord`. A field that is
absent, or present with the wrong type (an old or hand-edited record), reads as ``None`` (or an
empty section), never as a wrong number and never as a traceback; a file that is not a JSON
object is one error naming it.

The sections that have an owner of their own are read by it from :meth:`RunRecord.section`:
the confidence thresholds (:meth:`gaitlab.pose.thresholds.ConfidenceThresholds.from_run`), the
keypoint groups' quality (:mod:`gaitlab.report.quality`), the knees, the frame sets and the rig
check (the report).
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gaitlab import layout
from gaitlab.errors import GaitlabError, InputError
from gaitlab.io.atomic import read_json_object

__all__ = ["RecordedSession", "RunRecord"]


def _text(value: Any) -> str | None:
    """A non-empty string, else ``None``."""
    return value if isinstance(value, str) and value != "" else None


def _number(value: Any) -> float | None:
    """A finite number (not a bool), else ``None``."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    return float(value) if math.isfinite(value) else None


def _mapping(value: Any) -> dict[str, Any]:
    return dict(value) if isinstance(value, Mapping) else {}


@dataclass(frozen=True)
class RecordedSession:
    """``run.json["session"]``: the recording and what the clinic said of it."""

    path: str | None = None
    name: str | None = None
    patient_id: str | None = None
    session_date: str | None = None
    protocol: str | None = None
    notes: str | None = None
    duration_s: float | None = None

    @classmethod
    def from_mapping(cls, raw: Any, /) -> RecordedSession:
        """The section's fields, each ``None`` where absent or not of its type."""
        doc = _mapping(raw)
        pid = doc.get("patient_id")
        return cls(
            path=_text(doc.get("path")),
            name=_text(doc.get("name")),
            patient_id=None if pid is None or str(pid) == "" else str(pid),
            session_date=None if doc.get("session_date") in (None, "") else str(
                doc["session_date"]
            ),
            protocol=_text(doc.get("protocol")),
            notes=_text(doc.get("notes")),
            duration_s=_number(doc.get("duration_s")),
        )


@dataclass(frozen=True, eq=False)  # compared as the mapping it is
class RunRecord(Mapping[str, Any]):
    """One session folder's ``run.json``: typed fields, and the record as a read-only mapping.

    The sections with an owner of their own are passed to it as the mapping (or
    :meth:`section`); the top-level fields are read through the properties below.

    Attributes
    ----------
    raw : dict
        The record as read (``{}`` for a folder without one), for :meth:`section`.
    path : Path or None
        The file it was read from.
    """

    raw: dict[str, Any] = field(default_factory=dict)
    path: Path | None = None

    # --- reading ---------------------------------------------------------------------------

    @classmethod
    def read(
        cls, folder: Path | str, /, *, error: type[GaitlabError] = InputError,
        required: bool = False,
    ) -> RunRecord:
        """The record of a session folder; an empty one when it has none (unless ``required``).

        Raises
        ------
        error
            (``InputError`` unless given) The file cannot be read, is not JSON or not a JSON
            object; or it is absent and ``required``. One line naming the file.
        """
        path = Path(folder) / layout.RUN
        if not path.is_file():
            if required:
                raise error(f"{folder} has no run.json (run `gaitlab analyze` first)")
            return cls({}, None)
        return cls(read_json_object(path, error=error), path)

    @classmethod
    def try_read(cls, folder: Path | str, /) -> RunRecord | None:
        """The record, or ``None`` when the folder has none or it cannot be read."""
        try:
            record = cls.read(folder, required=True)
        except GaitlabError:
            return None
        return record

    @classmethod
    def of(cls, value: RunRecord | Mapping[str, Any] | None, /) -> RunRecord:
        """A record from a record, a mapping already read (tests, the batch index) or nothing."""
        if isinstance(value, RunRecord):
            return value
        return cls(_mapping(value), None)

    def __getitem__(self, key: str) -> Any:
        return self.raw[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self.raw)

    def __len__(self) -> int:
        return len(self.raw)

    def section(self, name: str, /) -> dict[str, Any]:
        """A section of the record as a dict (``{}`` when absent or not an object)."""
        return _mapping(self.raw.get(name))

    # --- the fields ------------------------------------------------------------------------

    @property
    def gaitlab_version(self) -> str | None:
        """The gaitlab that wrote it."""
        return _text(self.raw.get("gaitlab_version"))

    @property
    def session(self) -> RecordedSession:
        """The recording and what the clinic said of it."""
        return RecordedSession.from_mapping(self.raw.get("session"))

    @property
    def input_sha256(self) -> str | None:
        """SHA-256 of the recording analysed."""
        return _text(self.raw.get("input_sha256"))

    @property
    def config(self) -> dict[str, Any]:
        """The analysis options (``AnalyzeConfig.to_dict``)."""
        return self.section("config")

    @property
    def config_fingerprint(self) -> str | None:
        """The options' fingerprint (``AnalyzeConfig.fingerprint``)."""
        return _text(self.raw.get("config_fingerprint"))

    @property
    def models(self) -> list[dict[str, Any]]:
        """One entry per model file (``name``, ``file``, ``sha256``, …); malformed ones left out."""
        models = self.raw.get("models")
        return [dict(m) for m in models if isinstance(m, Mapping)] if isinstance(
            models, list
        ) else []

    @property
    def model_sha256s(self) -> list[str]:
        """The models' SHA-256s, sorted (the batch's rerun check; older records list them alone)."""
        models = self.raw.get("models")
        if not isinstance(models, list):
            return []
        return sorted(
            m if isinstance(m, str) else m["sha256"] for m in models
            if isinstance(m, str) or (isinstance(m, Mapping) and isinstance(m.get("sha256"), str))
        )

    @property
    def warnings(self) -> list[str]:
        """What the analysis worked around, one line each."""
        items = self.raw.get("warnings")
        return [str(w) for w in items if w is not None] if isinstance(items, list) else []

    @property
    def mean_conf(self) -> float | None:
        """Mean 2D-Stage confidence of the pose keypoints over the session."""
        return _number(self.raw.get("mean_conf"))

    @property
    def min_cycle_conf(self) -> float | None:
        """The confidence below which a cycle was invalid."""
        return _number(self.raw.get("min_cycle_conf"))

    @property
    def metrics_error(self) -> str | None:
        """Why no metrics could be computed, when none could."""
        return _text(self.raw.get("metrics_error"))

    @property
    def event_method(self) -> str | None:
        """The gait-event detector used."""
        return _text(self.raw.get("event_method"))

    @property
    def hs_correction(self) -> str | None:
        """The heel-strike correction the events were detected with."""
        return _text(self.raw.get("hs_correction"))

    @property
    def time_origin_ns(self) -> int | None:
        """The recording stamp of the trajectories' time 0, ns."""
        value = self.raw.get("time_origin_ns")
        if isinstance(value, bool):
            return None
        if isinstance(value, float) and math.isfinite(value) and value.is_integer():
            return int(value)  # a record rewritten by a tool that reads JSON numbers as floats
        return value if isinstance(value, int) else None
