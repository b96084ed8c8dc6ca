"""gaitlab's Plug-in Gait angles against the Plug-in Gait outputs stored in real C3D files.

For every C3D file that carries Vicon's own model outputs (``LHipAngles`` …), computes
:func:`gaitlab.gait.plugin_gait.plugin_gait_angles` twice: with the file's own joint centres and
segment points where it has them (``LKJC``, ``LFEO`` …: model "file", what the metrics engine
uses) and from the raw markers and the file's subject parameters alone
(:func:`~gaitlab.gait.plugin_gait.markers_only`: model "markers", the path of files without
them). Cuts both into cycles at the file's labelled heel strikes, and prints per file, model,
variable and side: the median per-cycle |ROM error|, the mean-curve RMSE after removing the mean
offset, and that offset (a Markdown table, as in docs/metrics-validation.md).

Run: ``.venv/bin/python examples/pig_validation.py [FILE.c3d ...]``
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

from gaitlab.errors import InputError
from gaitlab.gait.plugin_gait import (
    ANGLE_NAMES,
    compare_with_outputs,
    file_model_labels,
    markers_only,
    plugin_gait_angles,
)
from gaitlab.mocap.c3d import read_c3d

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_FILES: tuple[Path, ...] = (
    ROOT / "tests/data/c3d/btkdata_FunctionalWalk.c3d",
    ROOT / "tests/data/c3d/gaitalytics_test_small.c3d",
    ROOT / "tests/data/c3d/kineticstoolkit_walk.c3d",
    ROOT / "tests/data/mocap/c3d_pig_lowerbody_noHEE_c3dorg_2198928.c3d",
)
VARIABLES: tuple[str, ...] = tuple(
    v for v in ANGLE_NAMES if v not in ("knee_rotation_deg", "ankle_inversion_deg",
                                        "ankle_rotation_deg")
)
"""The angles docs/metrics-validation.md's table compares: every Plug-in Gait output but knee
rotation and the ankle's frontal and transverse angles."""


def table(paths: list[Path]) -> list[str]:
    """Markdown lines: a row per file, model and variable, left / right in each cell."""
    lines = [
        "| file | model | variable | cycles L / R | ROM error median L / R | curve RMSE L / R "
        "| offset L / R |",
        "|---|---|---|---|---|---|---|",
    ]
    notes: list[str] = []
    for path in paths:
        full = read_c3d(path)
        if not full.angles:
            continue
        models = [("file", full)] if file_model_labels(full) else []
        models.append(("markers", markers_only(full)))
        for model, trial in models:
            try:
                result = plugin_gait_angles(trial)
            except InputError as err:
                notes.append(f"- {path.name}: skipped ({err})")
                continue
            rows = compare_with_outputs(trial, result, variables=VARIABLES)
            by_var: dict[str, dict[str, object]] = {}
            for row in rows:
                by_var.setdefault(row.variable, {})[row.side] = row
            for variable in VARIABLES:
                sides = by_var.get(variable)
                if not sides:
                    continue

                def cell(attr: str, fmt: str, sides: dict[str, object] = sides) -> str:
                    return " / ".join(
                        format(getattr(sides[s], attr), fmt) if s in sides else "–"
                        for s in ("left", "right")
                    )

                lines.append(
                    f"| {path.stem} | {model} | {variable} | {cell('n_cycles', 'd')} "
                    f"| {cell('rom_error_median_deg', '.2f')}° | {cell('curve_rmse_deg', '.2f')}° "
                    f"| {cell('offset_deg', '+.2f')}° |"
                )
            if result.assumptions:
                notes.append(f"- {path.stem} ({model}): " + "; ".join(result.assumptions))
    return [*lines, "", *notes]


def main(argv: list[str]) -> int:
    paths = [Path(a) for a in argv] or list(DEFAULT_FILES)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # NaN frames of gappy markers
        lines = table(paths)
    sys.stdout.write("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
