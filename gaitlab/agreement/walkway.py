"""An instrumented walkway's per-footfall export (GAITRite, Zeno/PKMAS, Strideway) as a reference.

The walkway's software exports one row per footfall. gaitlab reads its own documented layout,
or any other through a column mapping (``--walkway-columns FILE``):

====================  =========  ==============================================================
column                required   meaning
====================  =========  ==============================================================
``side``              yes        ``left``/``right`` (or ``L``/``R``; other words by mapping)
``heel_strike_s``     yes        first contact of the footfall, s (the walkway's clock)
``toe_off_s``         yes        last contact of the footfall, s
``step_length_m``     no         the step that ends at this footfall: from the other foot's
                                 previous heel to this heel, along the walk, m
``stride_length_m``   no         from this foot's previous heel to this heel, m
``step_width_m``      no         this heel's distance from the line of the other foot's
                                 previous and next heels (base of support), m
====================  =========  ==============================================================

A mapping file (TOML or JSON) names the export's columns, scales them to gaitlab's units and
names its side words::

    [columns]
    side = "Foot"
    heel_strike_s = "First Contact (sec.)"
    toe_off_s = "Last Contact (sec.)"
    step_length_m = "Step Length (cm.)"
    [scale]
    step_length_m = 0.01        # cm → m
    [sides]
    left = "L"
    right = "R"

Cycles are formed as gaitlab forms them (:mod:`gaitlab.simulate.truth` defines the parameters):
from a footfall's heel strike to the next heel strike of the same foot, no longer than
:attr:`gaitlab.gait.cycles.ValidityOptions.max_stride_time_s` (a turn or a stop between passes
ends a pass); the step values are those of the footfall that ends the cycle.
"""

from __future__ import annotations

import json
import tomllib
from pathlib import Path
from typing import Any, Final

import numpy as np
import pandas as pd

from gaitlab.errors import InputError
from gaitlab.gait.cycles import ValidityOptions

__all__ = ["WALKWAY_COLUMNS", "read_walkway", "walkway_cycles"]

WALKWAY_COLUMNS: Final[dict[str, bool]] = {
    "side": True,
    "heel_strike_s": True,
    "toe_off_s": True,
    "step_length_m": False,
    "stride_length_m": False,
    "step_width_m": False,
}
"""gaitlab's walkway columns, each with whether it is required (the module's table)."""

_SIDE_WORDS: Final[dict[str, str]] = {"left": "left", "l": "left", "right": "right", "r": "right"}

PLAUSIBLE: Final[dict[str, tuple[float, float]]] = {
    "step_length_m": (-0.5, 2.0),
    "stride_length_m": (0.05, 4.0),
    "step_width_m": (-0.3, 0.8),
}
"""The range of each length a walking adult's or child's footfalls can have, m (a backward or
crossed-over step is negative): a value outside it is a unit the mapping did not scale
(centimetres read as metres) and is refused, not compared."""


def _read_mapping(path: Path, /) -> dict[str, Any]:
    try:
        text = path.read_text(encoding="utf-8")
        mapping = json.loads(text) if path.suffix.lower() == ".json" else tomllib.loads(text)
    except (OSError, ValueError) as err:  # tomllib.TOMLDecodeError is a ValueError
        raise InputError(f"cannot read walkway column mapping {path}: {err}") from err
    if not isinstance(mapping, dict) or not all(
        isinstance(mapping.get(s, {}), dict) for s in ("columns", "scale", "sides")
    ):
        raise InputError(
            f"walkway column mapping {path}: expected the tables columns, scale and sides "
            "(names to names, names to numbers)"
        )
    for name, factor in mapping.get("scale", {}).items():
        if isinstance(factor, bool) or not isinstance(factor, int | float) or factor <= 0:
            raise InputError(
                f"walkway column mapping {path}: [scale] {name} = {factor!r} is not a positive "
                "number"
            )
    unknown = sorted(set(mapping) - {"columns", "scale", "sides"})
    if unknown:
        raise InputError(
            f"walkway column mapping {path}: unknown section {unknown[0]!r} (expected columns, "
            "scale, sides)"
        )
    for section in ("columns", "scale", "sides"):
        names = sorted(set(mapping.get(section, {})) - set(WALKWAY_COLUMNS) - {"left", "right"})
        if names:
            raise InputError(
                f"walkway column mapping {path}: [{section}] {names[0]!r} is not one of "
                f"{', '.join(WALKWAY_COLUMNS)}"
            )
    return mapping


def _footfalls(raw: pd.DataFrame, mapping: dict[str, Any], path: Path, /) -> pd.DataFrame:
    """The export in gaitlab's columns and units, one row per footfall, in time order."""
    columns = {name: name for name in WALKWAY_COLUMNS} | dict(mapping.get("columns", {}))
    missing = [
        f"{columns[name]!r}" for name, required in WALKWAY_COLUMNS.items()
        if required and columns[name] not in raw
    ]
    if missing:
        raise InputError(
            f"walkway export {path} lacks the column(s) {', '.join(missing)} (it has "
            f"{', '.join(map(str, raw.columns[:8]))}; --walkway-columns maps another layout)"
        )
    out = pd.DataFrame(index=raw.index)
    words = {str(v).strip().lower(): k for k, v in mapping.get("sides", {}).items()}
    words = _SIDE_WORDS | words
    sides = raw[columns["side"]].astype(str).str.strip().str.lower().map(words)
    if sides.isna().any():
        bad = raw.loc[sides.isna(), columns["side"]].iloc[0]
        raise InputError(
            f"walkway export {path}: side {bad!r} is neither left nor right (name the side words "
            "in the mapping's [sides])"
        )
    out["side"] = sides
    for name in WALKWAY_COLUMNS:
        if name == "side" or columns[name] not in raw:
            continue
        values = pd.to_numeric(raw[columns[name]], errors="coerce")
        if WALKWAY_COLUMNS[name] and values.isna().any():
            row = int(np.flatnonzero(values.isna().to_numpy())[0])
            raise InputError(
                f"walkway export {path}: column {columns[name]!r} row {row + 1} is not a number"
            )
        out[name] = values.astype(float) * float(mapping.get("scale", {}).get(name, 1.0))
    _check_time_order(out, path)
    _check_lengths(out, columns, path)
    if (out["toe_off_s"] <= out["heel_strike_s"]).any():
        row = int(np.flatnonzero((out["toe_off_s"] <= out["heel_strike_s"]).to_numpy())[0])
        raise InputError(
            f"walkway export {path}: footfall {row + 1} leaves the floor before it lands "
            "(toe_off_s ≤ heel_strike_s)"
        )
    return out.sort_values("heel_strike_s", kind="stable").reset_index(drop=True)


def _check_time_order(footfalls: pd.DataFrame, path: Path, /) -> None:
    """Refuse an export whose heel strikes go back in time (passes on restarting clocks)."""
    back = np.flatnonzero(np.diff(footfalls["heel_strike_s"].to_numpy()) < 0)
    if back.size:
        raise InputError(
            f"walkway export {path}: heel_strike_s goes back in time at row {back[0] + 2} (each "
            "pass on its own clock?): give one pass per file, each on the recording's clock"
        )


def _check_lengths(footfalls: pd.DataFrame, columns: dict[str, str], path: Path, /) -> None:
    """Refuse a length outside :data:`PLAUSIBLE` (a unit left unscaled)."""
    for name, (lo, hi) in PLAUSIBLE.items():
        if name not in footfalls:
            continue
        values = footfalls[name].to_numpy(dtype=float)
        bad = np.isfinite(values) & ((values < lo) | (values > hi))
        if bad.any():
            row = int(np.flatnonzero(bad)[0])
            raise InputError(
                f"walkway export {path}: {columns[name]!r} {values[row]:g} in row {row + 1} is "
                f"no {name} in metres ({lo:g} to {hi:g}); scale it in the mapping's [scale]"
            )


def walkway_cycles(footfalls: pd.DataFrame, /) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Events and cycles of a walkway's footfalls (gaitlab's columns).

    Returns
    -------
    (events, cycles)
        ``time_s, side, kind`` and the cycles table's columns (``side, cycle, start_s, end_s,
        toe_off_s`` and the parameters the footfalls give), all cycles valid.
    """
    events = pd.concat([
        pd.DataFrame({"time_s": footfalls["heel_strike_s"], "side": footfalls["side"],
                      "kind": "heel_strike"}),
        pd.DataFrame({"time_s": footfalls["toe_off_s"], "side": footfalls["side"],
                      "kind": "toe_off"}),
    ]).sort_values("time_s", kind="stable").reset_index(drop=True)
    longest = ValidityOptions().max_stride_time_s
    rows: list[dict[str, Any]] = []
    for side in ("left", "right"):
        own = footfalls[footfalls["side"] == side].reset_index(drop=True)
        other = footfalls[footfalls["side"] != side]
        for k in range(len(own) - 1):
            start, end = float(own.at[k, "heel_strike_s"]), float(own.at[k + 1, "heel_strike_s"])
            stride = end - start
            if not 0 < stride <= longest:
                continue
            rows.append(_cycle_row(side, own, other, k, start, end, number=len(
                [r for r in rows if r["side"] == side])))
    cycles = pd.DataFrame(rows)
    if cycles.empty:
        raise InputError("the walkway export forms no gait cycle (no foot strikes twice in a pass)")
    return events, cycles.sort_values("start_s", kind="stable").reset_index(drop=True)


def _cycle_row(
    side: str, own: pd.DataFrame, other: pd.DataFrame, k: int, start: float, end: float, /, *,
    number: int,
) -> dict[str, Any]:
    """One cycle's parameters from the footfall that starts it and the one that ends it."""
    stride = end - start
    toe_off = float(own.at[k, "toe_off_s"])
    before = other.loc[other["heel_strike_s"] < end, "heel_strike_s"]
    step_time = end - float(before.iloc[-1]) if len(before) else np.nan
    both = _overlap_s(start, end, [(start, toe_off)],
                      list(zip(other["heel_strike_s"], other["toe_off_s"], strict=True)))
    row: dict[str, Any] = {
        "side": side, "cycle": number, "start_s": start, "end_s": end, "toe_off_s": toe_off,
        "stride_time_s": stride, "step_time_s": step_time,
        "cadence_steps_per_min": 120.0 / stride,
        "stance_pct": 100.0 * (toe_off - start) / stride,
        "swing_pct": 100.0 * (end - toe_off) / stride,
        "double_support_pct": 100.0 * both / stride,
        "single_support_pct": 100.0 * ((toe_off - start) - both) / stride,
    }
    for name in ("step_length_m", "stride_length_m", "step_width_m"):
        row[name] = float(own.at[k + 1, name]) if name in own else np.nan
    row["speed_m_s"] = row["stride_length_m"] / stride
    return row


def _overlap_s(
    start: float, end: float, a: list[tuple[float, float]], b: list[tuple[float, float]], /
) -> float:
    """Time within [start, end] covered by an interval of ``a`` and one of ``b`` at once, s."""
    total = 0.0
    for a0, a1 in a:
        for b0, b1 in b:
            lo, hi = max(a0, b0, start), min(a1, b1, end)
            total += max(0.0, hi - lo)
    return total


def read_walkway(path: Path | str, /, *, columns: Path | str | None = None) -> Any:
    """A walkway export as a :class:`gaitlab.agreement.measurements.Measurement`.

    Parameters
    ----------
    path : Path
        The export (CSV or tab-separated; the delimiter is sniffed).
    columns : Path, optional
        A column mapping (TOML or JSON, the module's layout).

    Raises
    ------
    InputError
        A column missing or not numeric, an unknown side word, a footfall ending before it
        starts, or no cycle.
    """
    from gaitlab.agreement.measurements import Measurement

    path = Path(path)
    mapping = _read_mapping(Path(columns)) if columns is not None else {}
    try:
        raw = pd.read_csv(path, sep=None, engine="python")
    except (OSError, ValueError, pd.errors.ParserError) as err:
        raise InputError(f"cannot read walkway export {path}: {err}") from err
    footfalls = _footfalls(raw, mapping, path)
    try:
        events, cycles = walkway_cycles(footfalls)
    except InputError as err:
        raise InputError(f"walkway export {path}: {err}") from err
    return Measurement("walkway", path, events, cycles, frame="walkway (no keypoints)",
                       notes=[f"{len(footfalls)} footfalls"])
