"""Benchmark: read + decode of session bags, frame sets/s (ROS1 raw and compressed; ROS2 too).

Writes its own test bags with :class:`gaitlab.bags.write.SessionBagWriter` (full 640×480
frames that compress like a recording: a smooth scene with sensor noise and holes, not random
pixels), then times :func:`gaitlab.bags.sync.iter_frame_sets` over them with 1 and 2 decode
threads. Run from a checkout::

    python benchmarks/bench_bag_read.py [--frames 150] [--formats ros1 mcap] [--keep DIR]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from gaitlab.bags.read import SessionReader
from gaitlab.bags.sync import iter_frame_sets
from gaitlab.bags.write import SessionBagWriter
from gaitlab.calibration import default_rig

PERIOD_NS = 33_333_333
STAMP0 = 1_700_000_000_000_000_000


def scene(i: int, cam: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A floor/wall depth ramp with a moving body-sized blob, noise and dead pixels."""
    yy, xx = np.mgrid[0:480, 0:640].astype(np.float32)
    depth = 1500 + 2.0 * yy + 400 * cam
    cx = 320 + 60 * np.sin(0.2 * i + cam)
    body = ((xx - cx) / 110) ** 2 + ((yy - 260) / 190) ** 2 < 1
    depth = np.where(body, 700 + 0.3 * xx, depth)
    depth += rng.normal(0, 3, depth.shape) * (depth / 1000) ** 2  # noise grows with distance
    depth = np.round(depth / 2) * 2
    depth[rng.random(depth.shape) < 0.02] = 0
    shade = np.clip(depth / 12, 0, 255)
    color = np.stack([shade, 0.8 * shade + 20 * body, 0.6 * shade + 40], axis=-1)
    color += rng.normal(0, 4, color.shape)
    return np.clip(color, 0, 255).astype(np.uint8), depth.astype(np.uint16)


def write_bag(
    path: Path, *, fmt: str, compressed: bool, frames: int, encode_threads: int = 1
) -> float:
    rng = np.random.default_rng(0)
    images = [scene(i % 30, c, rng) for i in range(30) for c in (0, 1)]
    t0 = time.perf_counter()
    with SessionBagWriter(
        path, fmt=fmt, compressed=compressed, rig=default_rig(), encode_threads=encode_threads
    ) as bag:
        for i in range(frames):
            stamp = STAMP0 + i * PERIOD_NS
            for c, cam in enumerate(("posture_camera", "gait_camera")):
                color, depth = images[2 * (i % 30) + c]
                bag.write_image(cam, "color", stamp, color)
                bag.write_image(cam, "depth", stamp, depth)
    return frames / (time.perf_counter() - t0)


def read_rate(path: Path, *, threads: int, gray: bool = False) -> tuple[float, float, int]:
    """Wall-clock frame sets/s and CPU ms per frame set (all threads) of read + sync + decode.

    The bag is opened (type-store set-up, a one-off ≈ 0.3 s) before the clock starts.
    """
    with SessionReader(path) as reader:
        t0, c0 = time.perf_counter(), time.process_time()
        n = 0
        for fs in iter_frame_sets(reader, threads=threads, gray=gray):
            assert fs.gait_depth is not None
            n += 1
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return n / wall, 1e3 * cpu / n, n


def size_mb(path: Path) -> float:
    if path.is_file():
        return path.stat().st_size / 1e6
    return sum(f.stat().st_size for f in path.rglob("*") if f.is_file()) / 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=150, help="frame sets per bag")
    parser.add_argument(
        "--formats", nargs="+", default=["ros1"], choices=["ros1", "mcap", "sqlite3"]
    )
    parser.add_argument("--keep", type=Path, help="write the bags here instead of a temp dir")
    parser.add_argument("--repeat", type=int, default=3, help="read passes (median reported)")
    parser.add_argument("--gray", action="store_true", help="decode colour to grayscale")
    parser.add_argument(
        "--encode-threads", type=int, default=2, help="writer's encode threads (compressed)"
    )
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.keep or Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        print(f"{args.frames} frame sets × 4 images, 640×480; median of {args.repeat} passes")
        print(
            f"{'bag':<18} {'MB':>7} {'write fs/s':>10}  read fs/s (CPU ms/fs), 1 thread | 2 threads"
        )
        for fmt in args.formats:
            for compressed in (False, True):
                name = f"{fmt}_{'compressed' if compressed else 'raw'}"
                path = folder / (f"{name}.bag" if fmt == "ros1" else name)
                w = write_bag(
                    path,
                    fmt=fmt,
                    compressed=compressed,
                    frames=args.frames,
                    encode_threads=args.encode_threads,
                )
                cells = []
                for threads in (1, 2):
                    runs = [
                        read_rate(path, threads=threads, gray=args.gray) for _ in range(args.repeat)
                    ]
                    assert all(n == args.frames for _, _, n in runs)
                    rate = float(np.median([r for r, _, _ in runs]))
                    cpu = float(np.median([c for _, c, _ in runs]))
                    cells.append(f"{rate:7.1f} ({cpu:5.2f})")
                print(f"{name:<18} {size_mb(path):7.1f} {w:10.1f}  {cells[0]} | {cells[1]}")


if __name__ == "__main__":
    main()
