"""Benchmark: peak memory of read + sync + decode does not grow with the session's length.

Writes a short and a long ROS1 bag with the session writer, then reads each in a fresh process
(two decode threads) and prints the peak RSS. Run from a checkout::

    python benchmarks/bench_bag_memory.py [--short 100] [--long 800] [--compressed]
"""

from __future__ import annotations

import argparse
import resource
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _read(path: Path) -> None:
    from gaitlab.bags.read import SessionReader
    from gaitlab.bags.sync import iter_frame_sets

    with SessionReader(path) as reader:
        n = sum(1 for _ in iter_frame_sets(reader, threads=2))
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"{n} frame sets, {path.stat().st_size / 1e9:.2f} GB: peak RSS {peak_mb:.0f} MB")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--short", type=int, default=100, help="frame sets of the short bag")
    parser.add_argument("--long", type=int, default=800, help="frame sets of the long bag")
    parser.add_argument("--compressed", action="store_true", help="JPEG + compressedDepth")
    parser.add_argument("--read", type=Path, help=argparse.SUPPRESS)  # child process
    args = parser.parse_args()
    if args.read:
        _read(args.read)
        return
    sys.path.insert(0, str(HERE))
    from bench_bag_read import write_bag

    with tempfile.TemporaryDirectory() as tmp:
        for n in (args.short, args.long):
            path = Path(tmp) / f"s{n}.bag"
            write_bag(path, fmt="ros1", compressed=args.compressed, frames=n, encode_threads=2)
            subprocess.run([sys.executable, __file__, "--read", str(path)], check=True)
            path.unlink()


if __name__ == "__main__":
    main()
