"""Run gaitlab's metrics on the real C3D trials and compare with their labels and angles.

For each file in tests/data/c3d (or a folder given): detected heel strikes / toe offs against
the lab's labelled ones (median and maximum absolute error, bias, missed and extra events inside the
labelled span), the cadence against the labelled events' cadence, and gaitlab's angles against
the file's Plug-in Gait angles (RMSE, offset, ROM difference per cycle).

Run: ``.venv/bin/python examples/metrics_c3d_validation.py [FOLDER]``
"""

from __future__ import annotations

import logging
import sys
from pathlib import Path

from gaitlab.gait import EventOptions, metrics_from_c3d
from gaitlab.gait.validation import compare_angles, compare_events, labelled_cadence

DEFAULT = Path(__file__).resolve().parents[1] / "tests" / "data" / "c3d"


def validate(folder: Path, *, options: EventOptions | None = None) -> list[dict]:
    """Per-file figures (a list of dicts) for every C3D in a folder."""
    rows = []
    for path in sorted(folder.glob("*.c3d")):
        result, trial = metrics_from_c3d(path, event_options=options, events="detect")
        ev = compare_events(result.events, trial.events)
        lab_cad = labelled_cadence(trial.events)
        span = (trial.events.time_s.min() - 0.05, trial.events.time_s.max() + 0.05)
        inside = result.events[result.events.time_s.between(*span)]
        det_cad = labelled_cadence(inside)
        assert result.time_s is not None and result.angles is not None
        angles = compare_angles(result.cycles, result.time_s, result.angles, trial.angles)
        rows.append(
            {
                "file": path.name,
                "events": ev,
                "cadence_labelled": lab_cad,
                "cadence_detected": det_cad,
                "cadence_error_pct": 100.0 * (det_cad - lab_cad) / lab_cad,
                "angles": angles,
                "dropped": trial.dropped_events,
                "frame": result.summary["frame"],
            }
        )
    return rows


def main(argv: list[str]) -> int:
    logging.basicConfig(level=logging.ERROR)
    folder = Path(argv[1]) if len(argv) > 1 else DEFAULT
    for row in validate(folder):
        hs, to = row["events"]["heel_strike"], row["events"]["toe_off"]
        print(
            f"{row['file']}: progression {row['frame']['progression']}, "
            f"vertical {row['frame']['vertical']}"
        )
        for name, e in (("HS", hs), ("TO", to)):
            print(
                f"  {name}: median {e['median_abs_ms']:.1f} ms, max {e['max_abs_ms']:.1f} ms, "
                f"bias {e['bias_ms']:+.1f} ms, {e['matched']}/{e['n_labelled']} matched, "
                f"missed {e['missed']}, extra {e['extra']}"
            )
        print(
            f"  cadence {row['cadence_detected']:.2f} vs labelled {row['cadence_labelled']:.2f} "
            f"steps/min ({row['cadence_error_pct']:+.2f} %)"
        )
        for line in row["dropped"]:
            print(f"  dropped label: {line}")
        if len(row["angles"]):
            print(row["angles"].round(1).to_string(index=False))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
