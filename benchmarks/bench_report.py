"""Benchmark: HTML + PDF report of a 10-minute session (issue 6 asks for < 10 s).

Run: ``.venv/bin/python benchmarks/bench_report.py [--minutes 10] [--repeat 3]``. The session
folder is synthetic (the test fixture writer: 2 × ~500 cycles, curves, events, run.json), since
only the report's own cost is measured here.
"""

from __future__ import annotations

import argparse
import logging
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from report_fixtures import write_session

from gaitlab.report import write_report

log = logging.getLogger("bench_report")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    cycle_s = 1.2
    n_cycles = int(args.minutes * 60 / cycle_s)
    with tempfile.TemporaryDirectory() as tmp:
        folder = write_session(
            Path(tmp) / "session", n_cycles=n_cycles, cycle_s=cycle_s, trajectories=True
        )
        earlier = write_session(Path(tmp) / "earlier", n_cycles=n_cycles, cycle_s=cycle_s, seed=9)
        for label, kwargs in (
            ("html+pdf", {}),
            ("html+pdf, norms + compare", {"norms": "schwartz2008-free", "compare": [earlier]}),
            ("html only", {"formats": ("html",)}),
        ):
            times = []
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                result = write_report(folder, overwrite=True, **kwargs)  # type: ignore[arg-type]
                times.append(time.perf_counter() - t0)
            pdf = result.pdf_path
            pages = ""
            if pdf is not None:
                import pypdfium2

                pages = f", {len(pypdfium2.PdfDocument(pdf))} PDF pages"
            log.info(
                "%s, %d cycles per side (%.0f min): median %.2f s of %d (min %.2f s)%s",
                label, n_cycles, args.minutes, statistics.median(times), len(times), min(times),
                pages,
            )


if __name__ == "__main__":
    main()
