"""An agreement study's folder: its tables, its record and its report, written whole.

=========================  ====================================================================
``agreement.csv``          one row per parameter, side and level (:func:`gaitlab.agreement.
                           study.agreement_table`; the parameter's SI unit is in its name)
``agreement_curves.csv``   per joint curve and side (:func:`~gaitlab.agreement.study.
                           curve_table`)
``agreement_keypoints.csv`` per keypoint (:func:`~gaitlab.agreement.study.keypoint_table`)
``matched_cycles.csv``     every matched cycle of every pair: ``pair`` and the pair's matched
                           table (the values every figure is computed from)
``agreement.json``         all of the above, each pair's inputs (with SHA-256), clock offset,
                           frame fit and warnings, the pairs that failed and why, the cycle
                           matching rule and the statistics' definitions
``report.html``,           the study report (:mod:`gaitlab.agreement.report`), in the
``report.pdf``             report's languages
=========================  ====================================================================

The folder is written under a temporary name and renamed when complete; an existing output is
replaced only with ``overwrite`` and only when gaitlab wrote it (:mod:`gaitlab.io.atomic`).
"""

from __future__ import annotations

import datetime as dt
import hashlib
import json
from collections.abc import Iterable
from pathlib import Path
from typing import Any, Final

import numpy as np
import pandas as pd

from gaitlab.agreement import align, stats
from gaitlab.agreement import study as study_module
from gaitlab.agreement.study import Pair, Study
from gaitlab.errors import OutputError
from gaitlab.io.atomic import atomic_path, check_output_path, json_ready

__all__ = ["OUTPUT_FILES", "check_study_output", "study_record", "write_study"]

OUTPUT_FILES: Final[tuple[str, ...]] = (
    "agreement.csv", "agreement_curves.csv", "agreement_keypoints.csv", "matched_cycles.csv",
    "agreement.json", "report.html", "report.pdf",
)


def check_study_output(out: Path, inputs: Iterable[Path], /, *, overwrite: bool) -> None:
    """Refuse an output folder that would lose something (before any work is done)."""
    check_output_path(out, overwrite=overwrite, what="agreement output", folder=True,
                      inputs=list(inputs))


def _sha256(path: Path, /) -> str | None:
    """SHA-256 of a file, or of a folder's sorted names and contents; None if unreadable."""
    digest = hashlib.sha256()
    try:
        files = [path] if path.is_file() else sorted(p for p in path.rglob("*") if p.is_file())
        for f in files:
            if f != path:
                digest.update(f.relative_to(path).as_posix().encode())
            with f.open("rb") as fh:
                while block := fh.read(1 << 20):
                    digest.update(block)
    except OSError:
        return None
    return digest.hexdigest()



def _records(table: pd.DataFrame, /) -> list[dict[str, Any]]:
    return [json_ready(r) for r in table.to_dict(orient="records")]


def _pair_record(pair: Pair, /) -> dict[str, Any]:
    sides = pair.matched["side"].value_counts().to_dict()
    return {
        "name": pair.spec.name,
        "session": {**pair.session.describe(), "sha256": _sha256(pair.spec.session)},
        "reference": {**pair.reference.describe(), "sha256": _sha256(pair.spec.reference)},
        "clock_offset": pair.offset.to_dict(),
        "frame_fit": pair.frame_fit.to_dict() if pair.frame_fit else None,
        "matched_cycles": {s: int(sides.get(s, 0)) for s in ("left", "right")},
        "warnings": list(pair.warnings),
    }


def study_record(study: Study, /) -> dict[str, Any]:
    """``agreement.json``'s content (JSON-ready)."""
    from gaitlab import __version__

    return json_ready({
        "gaitlab_version": __version__,
        "created_utc": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "difference": "session − reference",
        "pairs": [_pair_record(p) for p in study.pairs],
        "failed": [{"name": s.name, "session": str(s.session), "reference": str(s.reference),
                    "reason": why} for s, why in study.failed],
        "cycle_matching": study_module.CYCLE_MATCHING_RULE,
        "event_window_s": align.EVENT_WINDOW_S,
        "levels": {
            "cycle": "every matched cycle of every pair is one observation",
            "session": "one observation per pair and side: each system's mean over the pair's "
                       "matched cycles",
        },
        "statistics": {
            "library": f"numpy {np.__version__}, scipy (t and F distributions, linregress)",
            "limits_of_agreement": "bias ± 1.96 SD of the differences (Bland & Altman 1986); "
                                   "their 95 % CI half-width t·SD·√(1/n + 1.96²/(2(n−1))) "
                                   "(Bland & Altman 1999)",
            "proportional_bias": "slope of the differences on the pair means, p < "
                                 f"{stats.PROPORTIONAL_BIAS_ALPHA}",
            "icc": "ICC(2,1) two-way random, absolute agreement; ICC(3,1) two-way mixed, "
                   "consistency (Shrout & Fleiss 1979); 95 % CIs of McGraw & Wong 1996",
            "icc_bands": {word: bound for bound, word in stats.KOO_LI_BANDS},
            "percent_error": "100 · mean |difference| / mean |reference|",
            "cmc": "Kadaba et al. 1989 / Ferrari et al. 2010, between systems; null when not real",
            "pck_threshold_m": study_module.PCK_THRESHOLD_M,
        },
        "parameters": _records(study.parameters),
        "curves": _records(study.curves),
        "keypoints": _records(study.keypoints),
    })


def _matched_cycles(study: Study, /) -> pd.DataFrame:
    parts = [p.matched.assign(pair=p.spec.name) for p in study.pairs]
    table = pd.concat(parts, ignore_index=True)
    return table[["pair", *[c for c in table.columns if c != "pair"]]]


def write_study(
    study: Study, out: Path | str, /, *, overwrite: bool = False, language: str | None = None,
    pdf: bool = True,
) -> list[Path]:
    """Write the study folder whole (the module's table); return the files written.

    Raises
    ------
    OutputError
        When the folder cannot be written, exists without ``overwrite``, holds anything
        gaitlab did not write, or is or holds one of the study's inputs
        (:func:`check_study_output`, before anything is written).
    ReportError
        When the report cannot be rendered (nothing is left behind).
    """
    from gaitlab.agreement.report import render_study_report

    out = Path(out)
    inputs = [p for pair in study.pairs
              for p in (pair.spec.session, pair.spec.reference, pair.spec.walkway_columns) if p]
    check_study_output(out, inputs, overwrite=overwrite)  # never a folder gaitlab did not write
    record = study_record(study)
    html, pdf_bytes = render_study_report(study, record, language=language, pdf=pdf)
    tables = {
        "agreement.csv": study.parameters,
        "agreement_curves.csv": study.curves,
        "agreement_keypoints.csv": study.keypoints,
        "matched_cycles.csv": _matched_cycles(study),
    }
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(out, directory=True) as tmp:
            for name, table in tables.items():
                (tmp / name).write_text(table.to_csv(index=False, float_format="%.6g"),
                                        encoding="utf-8")
            (tmp / "agreement.json").write_text(
                json.dumps(record, indent=2, ensure_ascii=False, allow_nan=False) + "\n",
                encoding="utf-8",
            )
            (tmp / "report.html").write_text(html, encoding="utf-8")
            if pdf_bytes is not None:
                (tmp / "report.pdf").write_bytes(pdf_bytes)
    except OSError as err:
        raise OutputError(f"cannot write agreement output {out}: {err.strerror or err}") from err
    return sorted(p for p in out.iterdir() if p.name in OUTPUT_FILES)
