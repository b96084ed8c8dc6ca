"""A user's marker mapping (``--markers FILE``): keypoint → marker name or expression.

File format (TOML or JSON; keys are gaitlab keypoints, optionally under a ``keypoints`` table)::

    # my_lab.toml
    l_heel = "LCAL"                     # one marker (or BVH joint)
    l_knee = "mid(LLFE, LMFE)"          # the midpoint (mean) of several markers
    r_knee = "RLFE + RMFE"              # the same, written as a sum
    l_toe = ["LTOE", "mid(LMT1, LMT5)"] # alternatives: the first present wins, the next fill gaps

Marker names are matched as the marker-set tables match them (case, ``Subject:`` prefixes and
the separators ``. _ -`` ignored). Keypoints not in the file keep what the recognised marker set
gives them.
"""

from __future__ import annotations

import json
import re
import tomllib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from gaitlab import skeleton
from gaitlab.errors import InputError

__all__ = ["MarkerMapping", "parse_expression", "parse_mapping", "read_mapping_file"]

MarkerMapping = dict[str, tuple[tuple[str, ...], ...]]
"""Keypoint → alternatives, each a group of marker names whose mean is the keypoint."""

_MID = re.compile(r"^\s*(?:mid|mean)\s*\((.*)\)\s*$", re.IGNORECASE)


def parse_expression(text: str, /, *, where: str) -> tuple[str, ...]:
    """One alternative: ``"LHEE"``, ``"mid(A, B)"`` or ``"A + B"`` → the marker names averaged.

    Raises
    ------
    InputError
        An empty name or a malformed expression, naming ``where``.
    """
    match = _MID.match(text)
    body = match.group(1) if match else text
    sep = "," if match else "+"
    names = tuple(part.strip() for part in body.split(sep))
    if not names or any(not n or "(" in n or ")" in n for n in names):
        raise InputError(
            f"{where}: {text!r} is not a marker name or an expression "
            '(expected "NAME", "mid(A, B)" or "A + B")'
        )
    return names


def parse_mapping(raw: Mapping[str, Any], /, *, source: str = "mapping") -> MarkerMapping:
    """Validate a mapping (parsed TOML / JSON, or a Python dict) into :data:`MarkerMapping`.

    Values may be a string (one alternative), a list of strings (alternatives) or, as earlier
    gaitlab versions took, a list of lists of marker names (each list averaged).

    Raises
    ------
    InputError
        An unknown keypoint, or a value of the wrong type; the message names the key.
    """
    table = raw.get("keypoints", raw) if isinstance(raw.get("keypoints"), Mapping) else raw
    out: MarkerMapping = {}
    for key, value in table.items():
        if key not in skeleton.KEYPOINT_INDEX:
            raise InputError(
                f"{source}: mapping key {key!r} is not a gaitlab keypoint "
                f"(known: {', '.join(skeleton.KEYPOINTS)})"
            )
        where = f"{source}: {key}"
        if isinstance(value, str):
            out[key] = (parse_expression(value, where=where),)
            continue
        if not isinstance(value, Sequence) or not value:
            raise InputError(
                f"{where} must be a marker name, an expression or a list of them, got {value!r}"
            )
        alts: list[tuple[str, ...]] = []
        for alt in value:
            if isinstance(alt, str):
                alts.append(parse_expression(alt, where=where))
            elif isinstance(alt, Sequence) and alt and all(isinstance(a, str) for a in alt):
                names = [parse_expression(a, where=where) for a in alt]  # names, as in a string
                if any(len(n) != 1 for n in names):
                    raise InputError(f"{where}: {alt!r} must list marker names, not expressions")
                alts.append(tuple(n[0] for n in names))
            else:
                raise InputError(f"{where}: {alt!r} is not a marker name or a list of names")
        out[key] = tuple(alts)
    return out


def read_mapping_file(path: Path | str, /) -> MarkerMapping:
    """Read a ``--markers`` file (``.toml`` or ``.json``).

    Raises
    ------
    InputError
        The file is missing, not TOML / JSON, or holds an invalid mapping.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"--markers: mapping file {path} does not exist")
    text = path.read_text(encoding="utf-8", errors="replace")
    try:
        if path.suffix.lower() == ".json":
            raw = json.loads(text)
        else:
            raw = tomllib.loads(text)
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as err:
        kind = "JSON" if path.suffix.lower() == ".json" else "TOML"
        raise InputError(f"--markers: {path} is not valid {kind}: {err}") from err
    if not isinstance(raw, dict):
        raise InputError(f"--markers: {path} must hold a table keypoint → marker")
    return parse_mapping(raw, source=str(path))
