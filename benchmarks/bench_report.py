"""Benchmark: HTML + PDF report of a 10-minute session (issue 6 asks for < 10 s).

Run: ``.venv/bin/python benchmarks/bench_report.py [--minutes 10] [--repeat 3]``.

The session folder is what the real metrics engine makes of a simulated walk (simulator ground
truth → ``gaitlab.gait.compute_gait``; ~345 cycles per side at 0.5 m/s for 10 minutes, with
``trajectories.csv`` for the per-frame trunk plot), so the report's own cost is measured on
realistic tables. Both wall time and the process's CPU time are printed: on a shared machine
the wall time mostly measures the other users.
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

from support.report_fixtures import write_real_session

from gaitlab.report import write_report

log = logging.getLogger("bench_report")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    logging.getLogger("gaitlab.gait").setLevel(logging.ERROR)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        folder = write_real_session(Path(tmp) / "session", seed=7, duration_s=args.minutes * 60)
        earlier = write_real_session(Path(tmp) / "earlier", seed=8, duration_s=args.minutes * 60,
                                     session_date="2026-11-16")
        log.info("two %.0f-minute sessions simulated and analysed in %.1f s",
                 args.minutes, time.perf_counter() - t0)
        import pandas as pd

        n_cycles = len(pd.read_csv(folder / "cycles.csv"))
        for label, kwargs in (
            ("html+pdf", {}),
            ("html+pdf, norms + compare", {"norms": "schwartz2008-free", "compare": [earlier]}),
            ("html only", {"formats": ("html",)}),
        ):
            wall, cpu = [], []
            for _ in range(args.repeat):
                t0, c0 = time.perf_counter(), time.process_time()
                result = write_report(folder, overwrite=True, **kwargs)  # type: ignore[arg-type]
                wall.append(time.perf_counter() - t0)
                cpu.append(time.process_time() - c0)
            pages = ""
            if result.pdf_path is not None:
                import pypdfium2

                pages = f", {len(pypdfium2.PdfDocument(result.pdf_path))} PDF pages"
            log.info(
                "%s, %d cycles (%.0f min): wall median %.2f s (min %.2f), CPU median %.2f s "
                "of %d runs%s",
                label, n_cycles, args.minutes, statistics.median(wall), min(wall),
                statistics.median(cpu), len(wall), pages,
            )


if __name__ == "__main__":
    main()
