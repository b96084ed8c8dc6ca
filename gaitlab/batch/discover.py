"""Find the sessions of a batch: ROS bags and Smart Walker Database trials, with their metadata.

A batch input is a folder, searched recursively for

- ROS1 bags: files named ``*.bag``;
- ROS2 bags: folders that hold a ``metadata.yaml`` (not searched further);
- Smart Walker Database trials: folders that hold both ``posture_depth_registered/`` and
  ``gait_depth_registered/`` (see SMARTWALKER-DATABASE.md; not searched further),

or a single bag, or a manifest CSV (see :mod:`gaitlab.batch.manifest`). Hidden files and
folders (names starting with ``.``, which is also how unfinished atomic writes are named) and
simulator ground-truth folders (``*.truth``) are skipped.

Each session may carry a *sidecar*: a JSON object beside it, named after the session
(``session.bag.json`` or ``session.json`` for ``session.bag``; ``trial.json`` beside or
``session.json`` inside a folder session ``trial/``), with the keys ``patient_id``,
``session_date`` (ISO ``YYYY-MM-DD``), ``protocol`` and ``notes``; other keys are kept as
extra metadata. Patient and date are never guessed: a session without them is reported (see
:func:`gaitlab.batch.run.run_batch` for what happens to it), and every value records where it
came from.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import json
import logging
import os
import re
import unicodedata
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Final, Literal

from gaitlab.bags.kinds import bag_kind
from gaitlab.bags.swdb import DEPTH_FOLDERS
from gaitlab.errors import InputError
from gaitlab.metadata import clean_patient_id, clean_text, parse_session_date

log = logging.getLogger(__name__)

SessionKind = Literal["ros1", "ros2", "smartwalker", "missing"]

METADATA_FIELDS: Final[tuple[str, ...]] = ("patient_id", "session_date", "protocol", "notes")
"""The metadata a session carries into its report, the history and the CSV export."""

REQUIRED_METADATA: Final[tuple[str, ...]] = ("patient_id", "session_date")
"""Metadata without which a session cannot be placed in a patient's history."""

SWD_CAMERA_FOLDERS: Final[tuple[str, ...]] = tuple(DEPTH_FOLDERS.values())
"""Both depth folders make a raw trial; processed_data twins (CSVs only) are not searched."""
_SWD_TRIAL = re.compile(r"^(participant\d+)_(.+?)_((?:corner|corridor)\d+)$")
_SWD_STAMP = re.compile(r"^sync_(\d+)_(\d+)\.stamp$")



@dataclass(frozen=True)
class SessionMetadata:
    """Who and what a session is about.

    Attributes
    ----------
    patient_id : str or None
        The patient's identifier, verbatim (it may hold any printable characters; output
        folder names use :func:`safe_name` of it).
    session_date : str or None
        Date of the session, ISO ``YYYY-MM-DD``.
    protocol : str or None
        Protocol or condition (e.g. ``straight_0.5``, ``6MWT``).
    notes : str or None
        Free text from the clinician.
    extra : dict
        Other sidecar or manifest fields, kept verbatim.
    sources : dict of str to str
        For each field that has a value, where it came from (``sidecar x.json``,
        ``manifest.csv row 3``, ``Smart Walker Database folder name``).
    """

    patient_id: str | None = None
    session_date: str | None = None
    protocol: str | None = None
    notes: str | None = None
    extra: Mapping[str, Any] = field(default_factory=dict)
    sources: Mapping[str, str] = field(default_factory=dict)

    @property
    def missing(self) -> tuple[str, ...]:
        """The :data:`REQUIRED_METADATA` fields that have no value."""
        return tuple(name for name in REQUIRED_METADATA if getattr(self, name) is None)

    def to_dict(self) -> dict[str, Any]:
        """The fields as a JSON-ready dict (what ``analyze_session(metadata=…)`` receives).

        ``protocol`` becomes the record the report reads (:func:`protocol_record`).
        """
        out: dict[str, Any] = {name: getattr(self, name) for name in METADATA_FIELDS}
        speed = self.extra.get("walker_speed_m_s")  # a manifest column (checked there) or key
        ok = isinstance(speed, int | float) and not isinstance(speed, bool)
        out["protocol"] = protocol_record(self.protocol, speed_m_s=speed if ok else None)
        out["extra"] = dict(self.extra)
        out["metadata_sources"] = dict(self.sources)
        return out


@dataclass(frozen=True)
class SessionSpec:
    """One session of a batch, as found.

    Attributes
    ----------
    path : Path
        The bag file or folder (absolute).
    kind : str
        ``ros1``, ``ros2``, ``smartwalker``, or ``missing`` when ``path`` does not exist.
    name : str
        A readable name, unique within the input (the path relative to the input folder).
    origin : str
        Where the session was listed, for messages: ``folder scan`` or ``manifest.csv row 4``.
    metadata : SessionMetadata
    problem : str or None
        Why the session cannot be processed (a missing file, a bad sidecar), one line; the
        batch reports it as failed without running it.
    """

    path: Path
    kind: SessionKind
    name: str
    origin: str
    metadata: SessionMetadata = field(default_factory=SessionMetadata)
    problem: str | None = None


_PROTOCOL = re.compile(r"^(straight|left|right)[_ ]([0-9]*\.?[0-9]+)\s*(?:m/s)?(?:[/_ ,;].*)?$")


def protocol_record(
    text: str | None, /, *, speed_m_s: float | None = None
) -> dict[str, Any] | None:
    """The protocol as the session report reads it.

    ``{"name": text}``, plus ``path`` and ``speed_m_s`` when the text follows the Smart Walker
    protocol's naming (``straight_0.5``, ``left 0.3 m/s``, ``right_0.7/corner2``); a walker
    speed given on its own (``speed_m_s``, the manifest's ``walker_speed_m_s``) wins.
    """
    if text is None and speed_m_s is None:
        return None
    record: dict[str, Any] = {} if text is None else {"name": text}
    match = _PROTOCOL.match(text.strip()) if text is not None else None
    if match:
        record["path"] = match.group(1)
        record["speed_m_s"] = float(match.group(2))
    if speed_m_s is not None:
        record["speed_m_s"] = float(speed_m_s)
    return record


def protocol_text(value: Any, /) -> str | None:
    """The text of a recorded protocol (a :func:`protocol_record` or plain text)."""
    if value is None or value == "":
        return None
    if isinstance(value, dict):
        if value.get("name"):
            return str(value["name"])
        parts = [str(value[k]) for k in ("path", "speed_m_s") if value.get(k) is not None]
        return " ".join(parts) or None
    return str(value)


# --- names -----------------------------------------------------------------------------------

_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")


def safe_name(text: str, /, *, max_chars: int = 60) -> str:
    """Turn any text into a file-name component that cannot leave its folder.

    Characters other than ASCII letters, digits, ``.``, ``_`` and ``-`` become ``_``; leading
    and trailing ``.``, ``_``, ``-`` are removed (so ``..`` and hidden names cannot occur); when
    anything changed, a short hash of the original is appended so that distinct texts keep
    distinct names (``"../x"`` → ``"x-<hash>"``, ``"a/b"`` and ``"a_b"`` differ).

    Parameters
    ----------
    text : str
        Any text, e.g. a patient id.
    max_chars : int
        Longest kept prefix before the hash.

    Returns
    -------
    str
        Non-empty; starts and ends with a letter or digit (or the hash).
    """
    ascii_text = unicodedata.normalize("NFKD", text).encode("ascii", "ignore").decode("ascii")
    cleaned = _UNSAFE.sub("_", ascii_text).strip("._-")
    cleaned = re.sub(r"\.{2,}", ".", cleaned)[:max_chars].strip("._-")
    if cleaned == text and cleaned:
        return cleaned
    digest = hashlib.sha256(text.encode("utf-8")).hexdigest()[:8]
    return f"{cleaned}-{digest}" if cleaned else digest


def metadata_from_mapping(
    values: Mapping[str, Any], /, *, source: str
) -> SessionMetadata:
    """Build metadata from a sidecar object or a manifest row, recording ``source``.

    Raises
    ------
    InputError
        When a value is malformed (the message names ``source`` and the field).
    """
    patient_id = clean_patient_id(values.get("patient_id"), where=source)
    session_date = parse_session_date(values.get("session_date"), where=source)
    protocol = clean_text(values.get("protocol"), name="protocol", where=source, multiline=False)
    notes = clean_text(values.get("notes"), name="notes", where=source, multiline=True)
    extra = {k: v for k, v in values.items() if k not in METADATA_FIELDS}
    found = {
        "patient_id": patient_id,
        "session_date": session_date,
        "protocol": protocol,
        "notes": notes,
    }
    sources = {k: source for k, v in found.items() if v is not None}
    return SessionMetadata(
        patient_id=patient_id,
        session_date=session_date,
        protocol=protocol,
        notes=notes,
        extra=extra,
        sources=sources,
    )


def merge_metadata(
    strong: SessionMetadata, weak: SessionMetadata, /, *, conflict_is_error: bool
) -> SessionMetadata:
    """Combine two metadata records: ``strong`` wins where both have a value.

    Parameters
    ----------
    strong, weak : SessionMetadata
        E.g. a manifest row and a sidecar, or a sidecar and values read from a folder name.
    conflict_is_error : bool
        Raise when both give different values for a field, instead of letting ``strong`` win.

    Raises
    ------
    InputError
        On a conflict when ``conflict_is_error``, naming both sources.
    """
    values: dict[str, Any] = {}
    sources: dict[str, str] = {}
    for name in METADATA_FIELDS:
        a, b = getattr(strong, name), getattr(weak, name)
        if a is not None and b is not None and a != b and conflict_is_error:
            raise InputError(
                f"{name} is {a!r} in {strong.sources[name]} but {b!r} in {weak.sources[name]}"
            )
        if a is not None:
            values[name], sources[name] = a, strong.sources[name]
        elif b is not None:
            values[name], sources[name] = b, weak.sources[name]
        else:
            values[name] = None
    extra = {**dict(weak.extra), **dict(strong.extra)}
    return SessionMetadata(**values, extra=extra, sources=sources)


# --- sidecars ------------------------------------------------------------------------------


def sidecar_candidates(path: Path, /) -> list[Path]:
    """The sidecar file names that belong to a session, in order of precedence."""
    names = [path.with_name(path.name + ".json")]
    if path.suffix:
        names.append(path.with_name(path.stem + ".json"))
    if path.is_dir():
        names.append(path / "session.json")
    unique: list[Path] = []
    for name in names:
        if name not in unique:
            unique.append(name)
    return unique


def read_sidecar(path: Path, /) -> SessionMetadata:
    """Read the sidecar of a session (empty metadata when it has none).

    Raises
    ------
    InputError
        When the sidecar is not a JSON object, holds a malformed value, or when two sidecar
        files belong to the same session (which one would win would be a guess).
    """
    found = [p for p in sidecar_candidates(path) if p.is_file()]
    if not found:
        return SessionMetadata()
    if len(found) > 1:
        raise InputError(
            f"session {path.name} has {len(found)} sidecars ({', '.join(p.name for p in found)}): "
            "keep one"
        )
    sidecar = found[0]
    try:
        data = json.loads(sidecar.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise InputError(f"sidecar {sidecar} is not readable JSON: {err}") from err
    if not isinstance(data, dict):
        raise InputError(f"sidecar {sidecar} must hold a JSON object, got {type(data).__name__}")
    return metadata_from_mapping(data, source=f"sidecar {sidecar.name}")


def smartwalker_metadata(folder: Path, /) -> SessionMetadata:
    """Metadata that a Smart Walker Database trial folder states by its layout.

    The dataset names trial folders ``participantNN_<seq>_<rep>`` and stores the Xsens start
    time as ``sync_<sec>_<frac>.stamp``; the participant becomes the patient id, ``<seq>/<rep>``
    the protocol and the stamp's UTC date the session date. Each value's source says so.
    """
    values: dict[str, Any] = {}
    sources: dict[str, str] = {}
    match = _SWD_TRIAL.match(folder.name)
    if match:
        values["patient_id"] = match.group(1)
        values["protocol"] = f"{match.group(2)}/{match.group(3)}"
        sources["patient_id"] = sources["protocol"] = "Smart Walker Database folder name"
    for entry in sorted(folder.iterdir()):
        stamp = _SWD_STAMP.match(entry.name)
        if stamp:
            day = dt.datetime.fromtimestamp(int(stamp.group(1)), tz=dt.UTC).date()
            values["session_date"] = day.isoformat()
            sources["session_date"] = f"Smart Walker Database stamp {entry.name}"
            break
    return SessionMetadata(**values, sources=sources)


# --- finding sessions ------------------------------------------------------------------------


def session_kind(path: Path, /) -> SessionKind | None:
    """What kind of session ``path`` is, or ``None`` when it is none."""
    kind = bag_kind(path)
    if kind is not None:
        return kind
    if path.is_dir() and all((path / name).is_dir() for name in SWD_CAMERA_FOLDERS):
        return "smartwalker"
    return None


def describe_session(
    path: Path, /, *, name: str, origin: str, listed: SessionMetadata | None = None
) -> SessionSpec:
    """Build the spec of one session: its kind and its merged metadata.

    Parameters
    ----------
    path : Path
        The bag file or folder.
    name : str
        Readable name unique within the batch.
    origin : str
        Where it was listed (for messages).
    listed : SessionMetadata, optional
        Metadata given where it was listed (a manifest row); it must agree with the sidecar.

    Returns
    -------
    SessionSpec
        With ``problem`` set (and nothing raised) when the session cannot be used.
    """
    path = Path(os.path.abspath(path))
    listed = listed or SessionMetadata()
    if not path.exists():
        return SessionSpec(
            path, "missing", name, origin, listed, problem=f"{origin}: {path} does not exist"
        )
    kind = session_kind(path)
    if kind is None:
        return SessionSpec(
            path,
            "missing",
            name,
            origin,
            listed,
            problem=(
                f"{origin}: {path} is not a session (expected a ROS1 .bag file, a ROS2 bag "
                "folder with metadata.yaml, or a Smart Walker Database trial folder)"
            ),
        )
    try:
        metadata = merge_metadata(listed, read_sidecar(path), conflict_is_error=True)
        if kind == "smartwalker":
            metadata = merge_metadata(
                metadata, smartwalker_metadata(path), conflict_is_error=False
            )
    except InputError as err:
        return SessionSpec(path, kind, name, origin, listed, problem=f"{origin}: {err}")
    return SessionSpec(path, kind, name, origin, metadata)


def _relative_name(path: Path, root: Path) -> str:
    rel = path.relative_to(root)
    parts = list(rel.parts)
    if parts and parts[-1].endswith(".bag"):
        parts[-1] = parts[-1][: -len(".bag")]
    return "/".join(parts) or path.name


def scan_folder(root: Path, /, *, exclude: Iterable[Path] = ()) -> list[SessionSpec]:
    """Find every session below ``root`` (see the module notes), sorted by path.

    Parameters
    ----------
    root : Path
        Folder to search.
    exclude : iterable of Path
        Folders not to search (the batch's own output when it lies inside ``root``).

    Raises
    ------
    InputError
        When ``root`` is not a folder.
    """
    root = Path(os.path.abspath(root))
    if not root.is_dir():
        raise InputError(f"batch input {root} is not a folder")
    excluded = {Path(os.path.abspath(p)) for p in exclude}
    specs: list[SessionSpec] = []
    for here, dirs, files in os.walk(root, followlinks=False):
        folder = Path(here)
        keep = []
        for name in sorted(dirs):
            sub = folder / name
            if name.startswith(".") or name.endswith(".truth") or sub in excluded:
                continue
            if session_kind(sub) is not None:
                specs.append(
                    describe_session(sub, name=_relative_name(sub, root), origin="folder scan")
                )
            else:
                keep.append(name)
        dirs[:] = keep
        for name in sorted(files):
            path = folder / name
            if name.startswith(".") or not name.endswith(".bag"):
                continue
            specs.append(
                describe_session(path, name=_relative_name(path, root), origin="folder scan")
            )
    specs.sort(key=lambda s: s.name)
    log.info("found %d sessions in %s", len(specs), root)
    return specs


def discover(source: Path, /, *, exclude: Iterable[Path] = ()) -> list[SessionSpec]:
    """The sessions of a batch input: a folder, a single bag, or a manifest CSV.

    Raises
    ------
    InputError
        When ``source`` does not exist or is none of these.
    """
    from gaitlab.batch.manifest import read_manifest

    source = Path(source)
    if not source.exists():
        raise InputError(f"batch input {source} does not exist")
    if source.is_file() and source.suffix.lower() == ".csv":
        return read_manifest(source)
    kind = session_kind(source)
    if kind is not None:
        spec = describe_session(source, name=_relative_name(source, source.parent), origin="input")
        return [spec]
    if source.is_dir():
        return scan_folder(source, exclude=exclude)
    raise InputError(
        f"batch input {source} is neither a folder, a bag, nor a manifest .csv"
    )


def with_problem(spec: SessionSpec, problem: str, /) -> SessionSpec:
    """A copy of ``spec`` marked as not processable for ``problem``."""
    return replace(spec, problem=problem)
