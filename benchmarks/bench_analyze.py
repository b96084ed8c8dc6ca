"""Throughput and memory of ``gaitlab analyze``: each stage alone, the bound they set, end to end.

Usage::

    .venv/bin/python benchmarks/bench_analyze.py [--duration-s 20] [--kinds raw compressed mcap]
        [--cache DIR] [--repeats 1] [--check-half] [--memory-minutes 30] [--json FILE]
        [--threads N] [--decode-threads N] [--pose-workers N] [--batch 16]

For each kind of bag — ROS1 raw, ROS1 compressed (JPEG colour, compressedDepth PNG depth) and
ROS2 mcap compressed — it simulates a session of ``--duration-s`` once into the cache folder
(``gaitlab simulate``'s default scenario, seed 2024) and measures, in one run:

* each stage alone, one thread, as CPU ms per frame set (``time.process_time``): read
  (rosbags deserialisation + synchronisation), decode (the four images, as analyze decodes
  them), pre-process (into the model input), 2D-Stage (batch ``--batch``), 3D-Stage (depth at
  the keypoints, lifter features, lifting, walker frame);
* the bound those costs set: ``cores / sum`` frame sets/s;
* end to end: :func:`gaitlab.analyze.analyze_session` in a child process (with its HTML
  report), its pose loop (first frame set read to the last 3D keypoints: the stages of the
  bound) in frame sets/s, its share of the bound, and the loop's CPU per frame set (all
  threads) — on a loaded machine the wall rate suffers but the CPU figure shows whether the
  overlap costs extra work; beside it the whole command (the child's wall time: interpreter
  start, imports, models, loop, metrics, tables, report) in frame sets/s and its share of the
  bound;
* the child's peak RSS (VmHWM).

Stage-alone and end-to-end runs alternate ``--repeats`` times; the medians are printed with
the load average beside them (other users' jobs slow both, unevenly).

``--check-half`` also compares analyze's half-size JPEG decoding with full-size decoding on
the compressed session (2D keypoints in px, 3D keypoints in mm). ``--memory-minutes M``
measures the peak RSS of a whole ``analyze`` of an M-minute session, made by reading the
compressed session over and over through the bag source (stamps shifted by its length each
time; no long bag needs to be written).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

KINDS = ("raw", "compressed", "mcap")
LABELS = {"raw": "ROS1 raw", "compressed": "ROS1 compressed", "mcap": "ROS2 mcap compressed"}
SEED = 2024
STAGES = ("read", "decode", "preprocess", "pose_2d", "pose_3d")


def cores() -> int:
    """CPU cores this process may use."""
    return len(os.sched_getaffinity(0))


def load_average() -> float:
    """1-minute load average."""
    return round(os.getloadavg()[0], 2)


def session_path(cache: Path, kind: str, duration_s: float) -> Path:
    """The cached session of a kind (simulated on first use)."""
    name = f"{kind}_{duration_s:g}s"
    path = cache / (name if kind == "mcap" else f"{name}.bag")
    if not path.exists():
        from gaitlab.simulate.scenario import Scenario
        from gaitlab.simulate.session import simulate_session

        simulate_session(
            path,
            Scenario(duration_s=duration_s, seed=SEED),
            fmt="mcap" if kind == "mcap" else "ros1",
            compressed=kind != "raw",
            progress=False,
        )
    return path


# --- each stage alone -------------------------------------------------------------------------


class _SerialStages:
    """The pose stages on one thread, one after the other, each stage's CPU time summed."""

    def __init__(self, estimator: Any, rig: Any, *, batch: int, jpeg_half: bool) -> None:
        self.estimator = estimator
        self.estimator.batch_size = batch
        self.rig = rig
        self.batch = batch
        self.jpeg_half = jpeg_half
        self.cost = dict.fromkeys(STAGES, 0.0)
        self.frame_sets = 0
        self._pending: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []

    def _decode(self, stream: str, msg: Any) -> np.ndarray:
        from gaitlab.bags import images

        if stream.endswith("_depth"):
            return images.decode_depth(msg)
        return images.decode_color(msg, gray=True, jpeg_half=self.jpeg_half)

    def frame_set(self, items: dict[str, tuple[int, Any]]) -> None:
        """Decode and pre-process one matched frame set; run the models on a full batch."""
        from gaitlab.pose.preprocess import preprocess_frame_set

        t0 = time.process_time()
        im = {k: self._decode(k, msg) for k, (_, msg) in items.items()}
        t1 = time.process_time()
        x = preprocess_frame_set(
            im["posture_color"], im["posture_depth"], im["gait_color"], im["gait_depth"],
            size=self.estimator.contract.input_size_hw,
        )
        self.cost["decode"] += t1 - t0
        self.cost["preprocess"] += time.process_time() - t1
        self._pending.append((x, im["posture_depth"], im["gait_depth"]))
        self.frame_sets += 1
        if len(self._pending) == self.batch:
            self.flush()

    def flush(self) -> None:
        """Both models on the frame sets waiting."""
        from gaitlab.pose.keypoints import lifter_features, sample_depth
        from gaitlab.pose.preprocess import model_to_camera_px

        if not self._pending:
            return
        est, rig = self.estimator, self.rig
        x = np.stack([p[0] for p in self._pending])
        depth = (np.stack([p[1] for p in self._pending]), np.stack([p[2] for p in self._pending]))
        self._pending = []
        t0 = time.process_time()
        uv_model, _ = est.infer_2d(x)
        t1 = time.process_time()
        uv, cam = model_to_camera_px(uv_model, size=est.contract.input_size_hw)
        depth_m, _ = sample_depth(depth, uv, cam, window_px=est.depth_window_px)
        feats = lifter_features(uv, cam, depth_m, rig, depth_range_m=est.contract.depth_range_m)
        # analyze lifts the whole recording at once; batch by batch, each frame set's window
        # filled with itself, the 3D-Stage does the same work per frame set
        rig.posture.to_walker(est.lift(est.lifter_input(feats, rig)))
        self.cost["pose_2d"] += t1 - t0
        self.cost["pose_3d"] += time.process_time() - t1


def stage_costs(bag: Path, *, batch: int, limit: int) -> dict[str, Any]:
    """CPU seconds per frame set of each stage alone on one thread, decoded as analyze does.

    Messages are read and synchronised (:class:`gaitlab.bags.sync.Synchronizer`, the stream's
    own settings), then each matched frame set goes through the stages in this thread.
    """
    from gaitlab.analyze.config import AnalyzeConfig
    from gaitlab.analyze.pipeline import _BagSource
    from gaitlab.bags.sync import Synchronizer
    from gaitlab.pose.onnx import load_default_models

    estimator = load_default_models(threads=1)
    source = _BagSource(bag, AnalyzeConfig())
    try:
        stream = source.frame_sets(
            decode_threads=1, model_size_hw=estimator.contract.input_size_hw
        )
        stages = _SerialStages(estimator, source.rig, batch=batch, jpeg_half=stream.jpeg_half)
        ref = stream.sync
        sync = Synchronizer(ref.names, reference=ref.reference, tolerance_ns=ref.tolerance_ns)
        t_read = time.process_time()
        for key, stamp, msg in source.reader.messages():
            matches = sync.push(key, stamp, msg)
            if not matches:
                continue
            stages.cost["read"] += time.process_time() - t_read
            for _, items in matches:
                stages.frame_set(items)
            if stages.frame_sets >= limit:
                break
            t_read = time.process_time()
        stages.flush()
    finally:
        source.close()
    n = stages.frame_sets
    return {
        "per_frame_set_s": {k: v / n for k, v in stages.cost.items()},
        "frame_sets": n,
        "jpeg_half": stream.jpeg_half,
    }


# --- end to end -------------------------------------------------------------------------------


class _LoopedSource:
    """A bag source read ``times`` over, stamps shifted by its span each time: a long session.

    The frame sets are the bag's, so the pose stages do the work of a session ``times`` as
    long; odometry is left out (it would cover the first pass only).
    """

    def __init__(self, inner: Any, times: int) -> None:
        self.inner = inner
        self.times = times
        self.rig = inner.rig
        self.cameras = inner.cameras
        self.warnings = inner.warnings
        self.expected_frame_sets = (inner.expected_frame_sets or 0) * times or None
        self._last: Any = None

    def frame_sets(self, **options: Any) -> Any:
        """The inner source's frame sets, ``times`` over."""
        import dataclasses

        index = 0
        offset_ns = 0
        for _ in range(self.times):
            self._last = self.inner.frame_sets(**options)
            first = last = None
            for fs in self._last:
                first = fs.time_ns if first is None else first
                last = fs.time_ns
                yield dataclasses.replace(fs, index=index, time_ns=fs.time_ns + offset_ns)
                index += 1
            if first is None or last is None:
                return
            offset_ns += last - first + 33_333_333

    def sync_stats(self, stream: Any) -> dict[str, Any]:
        """The last pass's synchronisation counts."""
        del stream
        return dict(self.inner.sync_stats(self._last))

    def odometry(self) -> None:
        """None: see the class notes."""
        return None

    def describe(self) -> dict[str, Any]:
        """The inner source's, with the number of passes."""
        return {**self.inner.describe(), "looped": self.times}

    def close(self) -> None:
        """Close the bag."""
        self.inner.close()


def child_analyze(
    bag: str, out: str, loops: int, report: bool, threads: dict[str, Any]
) -> dict[str, Any]:
    """In the child process: analyze one session (``loops`` > 1: looped); its figures."""
    from gaitlab.analyze import AnalyzeConfig, analyze_session, pipeline

    if loops > 1:
        open_source = pipeline.open_source
        pipeline.open_source = lambda s, c: _LoopedSource(open_source(s, c), loops)  # type: ignore[assignment]
    formats = ("html",) if report else ()  # the whole command's HTML report, as users run it
    config = AnalyzeConfig(report_formats=formats, **threads)
    result = analyze_session(bag, out, config=config, overwrite=True, progress=False)
    t = result.run["timings_s"]
    with open("/proc/self/status") as fh:  # VmHWM: ru_maxrss would carry the parent's
        hwm_kb = next(int(line.split()[1]) for line in fh if line.startswith("VmHWM"))
    return {
        "frame_sets": result.n_frame_sets,
        "timings_s": t,
        "threads": result.run["threads"],
        "peak_rss_mb": hwm_kb / 1024,
    }


def end_to_end(
    bag: Path, out: Path, *, loops: int = 1, report: bool = False,
    threads: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """``analyze_session`` in a child process: the pose loop's rate and CPU, peak RSS.

    ``threads``: AnalyzeConfig's ``threads``, ``decode_threads``, ``pose_workers``,
    ``batch_size`` where given (else analyze's defaults).
    """
    args = json.dumps({"bag": str(bag), "out": str(out), "loops": loops, "report": report,
                       "threads": threads or {}})
    started = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, __file__, "--child", args], capture_output=True, text=True
    )
    wall_s = time.perf_counter() - started  # the whole command: start-up, loop, metrics, report
    if proc.returncode != 0:
        raise SystemExit(f"error: analyze of {bag} failed in the child process:\n{proc.stderr}")
    res = json.loads(proc.stdout.strip().splitlines()[-1])
    t, n = res["timings_s"], res["frame_sets"]
    return {
        "frame_sets": n,
        "loop_fs_per_s": n / t["pose_loop"],
        "loop_cpu_ms_per_fs": 1e3 * t["pose_loop_cpu"] / n,
        "analyze_total_s": t["total"],
        "whole_fs_per_s": n / wall_s,
        "peak_rss_mb": round(res["peak_rss_mb"], 1),
        "threads": res["threads"],
        "load": load_average(),
    }


# --- half-size JPEG decoding ------------------------------------------------------------------


def half_size_agreement(bag: Path, *, limit: int) -> dict[str, float]:
    """Half-size against full-size JPEG decoding on a compressed session: the keypoints' change.

    Both runs are ``estimate_track`` with one thread (the same numbers as any thread count).
    """
    import itertools

    from gaitlab.analyze.config import AnalyzeConfig
    from gaitlab.analyze.pipeline import filter_track
    from gaitlab.bags.read import SessionReader
    from gaitlab.bags.sync import iter_frame_sets
    from gaitlab.pose.onnx import load_default_models
    from gaitlab.pose.stream import estimate_track

    estimator = load_default_models(threads=1)
    tracks = []
    with SessionReader(bag) as reader:
        for half in (False, True):
            stream = iter_frame_sets(reader, gray=True, jpeg_half=half)
            tracks.append(estimate_track(itertools.islice(stream, limit), estimator, reader.rig,
                                         knees=AnalyzeConfig().knees))
    full, half_ = tracks
    uv = np.linalg.norm(full.uv_px - half_.uv_px, axis=-1)
    found = [np.isfinite(t.keypoints_walker_m).all(-1) for t in tracks]
    both = found[0] & found[1]
    mm = 1e3 * np.linalg.norm(full.keypoints_walker_m - half_.keypoints_walker_m, axis=-1)[both]
    # what the user's trajectories.csv holds: after analyze's default filter
    time_s = (full.time_ns - full.time_ns[0]) * 1e-9
    filtered = [
        filter_track(time_s, t.keypoints_walker_m, config=AnalyzeConfig())[0] for t in tracks
    ]
    f_mm = 1e3 * np.linalg.norm(filtered[0] - filtered[1], axis=-1)
    f_mm = f_mm[np.isfinite(f_mm)]
    return {
        "frame_sets": len(full.time_ns),
        "uv_px_median": float(np.median(uv)),
        "uv_px_p99": float(np.percentile(uv, 99)),
        "uv_px_max": float(uv.max()),
        "conf_max_abs": float(np.abs(full.conf - half_.conf).max()),
        "xyz_mm_median": float(np.median(mm)),
        "xyz_mm_p99": float(np.percentile(mm, 99)),
        "xyz_mm_max": float(mm.max()),
        "found_in_one_only": int((found[0] != found[1]).sum()),
        "filtered_xyz_mm_median": float(np.median(f_mm)),
        "filtered_xyz_mm_p99": float(np.percentile(f_mm, 99)),
        "filtered_xyz_mm_max": float(f_mm.max()),
    }


# --- the report -------------------------------------------------------------------------------


def measure_kind(
    bag: Path, cache: Path, *, batch: int, limit: int, repeats: int, threads: dict[str, Any]
) -> dict[str, Any]:
    """Stage-alone costs and end-to-end runs, alternating ``repeats`` times; their medians."""
    n_cores = cores()
    stage_runs, e2e_runs = [], []
    for _ in range(repeats):
        stage_runs.append(stage_costs(bag, batch=batch, limit=limit) | {"load": load_average()})
        e2e_runs.append(
            end_to_end(bag, cache / f"out_{bag.stem}", report=True, threads=threads)
        )
    per_stage = {
        k: statistics.median(r["per_frame_set_s"][k] for r in stage_runs) for k in STAGES
    }
    total = sum(per_stage.values())
    bound = n_cores / total
    rate = statistics.median(r["loop_fs_per_s"] for r in e2e_runs)
    whole = statistics.median(r["whole_fs_per_s"] for r in e2e_runs)
    return {
        "bag": str(bag),
        "jpeg_half": stage_runs[0]["jpeg_half"],
        "per_stage_cpu_ms": {k: round(v * 1e3, 3) for k, v in per_stage.items()},
        "sum_cpu_ms": round(total * 1e3, 3),
        "cores": n_cores,
        "bound_fs_per_s": round(bound, 1),
        "end_to_end_fs_per_s": round(rate, 1),
        "share_of_bound": round(rate / bound, 3),
        "whole_fs_per_s": round(whole, 1),
        "whole_share_of_bound": round(whole / bound, 3),
        "end_to_end_cpu_ms_per_fs": round(
            statistics.median(r["loop_cpu_ms_per_fs"] for r in e2e_runs), 3
        ),
        "peak_rss_mb": max(r["peak_rss_mb"] for r in e2e_runs),
        "load_stage_runs": [r["load"] for r in stage_runs],
        "load_end_to_end_runs": [r["load"] for r in e2e_runs],
        "end_to_end_runs": e2e_runs,
    }


def print_table(report: dict[str, Any]) -> None:
    """The Markdown table the README and docs quote."""
    results = report["kinds"]
    print(f"\n{report['machine']}, {report['started_utc']}, {report['duration_s']:g} s sessions")
    cols = " | ".join(STAGES)
    print(f"\n| bag | {cols} | sum | bound | pose loop | share | whole command | share | "
          "e2e CPU | peak RSS | load |")
    print("|" + "---|" * (len(STAGES) + 10))
    for kind, r in results.items():
        ms = " | ".join(f"{r['per_stage_cpu_ms'][k]:.2f}" for k in STAGES)
        loads = r["load_stage_runs"] + r["load_end_to_end_runs"]
        print(
            f"| {LABELS[kind]} | {ms} | {r['sum_cpu_ms']:.2f} ms | "
            f"{r['bound_fs_per_s']:.0f} fs/s | "
            f"{r['end_to_end_fs_per_s']:.0f} fs/s | {r['share_of_bound']:.2f} | "
            f"{r['whole_fs_per_s']:.0f} fs/s | {r['whole_share_of_bound']:.2f} | "
            f"{r['end_to_end_cpu_ms_per_fs']:.2f} ms | {r['peak_rss_mb']:.0f} MB | "
            f"{min(loads):.1f}–{max(loads):.1f} |"
        )


def main() -> None:
    """Parse the options, measure every kind asked for, print JSON and the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration-s", type=float, default=20.0, help="session length, s")
    ap.add_argument("--kinds", nargs="+", choices=KINDS, default=list(KINDS))
    ap.add_argument("--cache", type=Path, default=Path("data-cache/bench"))
    ap.add_argument("--batch", type=int, default=16, help="frame sets per 2D-Stage run")
    ap.add_argument("--stage-frames", type=int, default=300, help="frame sets timed alone")
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--check-half", action="store_true")
    ap.add_argument("--memory-minutes", type=float, default=0.0)
    ap.add_argument("--json", type=Path)
    for name in ("threads", "decode_threads", "pose_workers"):
        ap.add_argument(f"--{name.replace('_', '-')}", type=int, default=None,
                        help=f"analyze's {name} (default: analyze's own choice)")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        print(json.dumps(child_analyze(**json.loads(args.child))))
        return
    args.cache.mkdir(parents=True, exist_ok=True)
    threads: dict[str, Any] = {
        k: getattr(args, k) for k in ("threads", "decode_threads", "pose_workers")
        if getattr(args, k) is not None
    }
    if args.batch != 16:
        threads["batch_size"] = args.batch
    report: dict[str, Any] = {
        "machine": _machine(),
        "duration_s": args.duration_s,
        "started_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "kinds": {},
    }
    for kind in args.kinds:
        bag = session_path(args.cache, kind, args.duration_s)
        report["kinds"][kind] = measure_kind(
            bag, args.cache, batch=args.batch, limit=args.stage_frames, repeats=args.repeats,
            threads=threads,
        )
        print(f"{kind}: {json.dumps(report['kinds'][kind])}", file=sys.stderr, flush=True)
    if args.check_half:
        bag = session_path(args.cache, "compressed", args.duration_s)
        report["half_size_jpeg"] = half_size_agreement(bag, limit=args.stage_frames)
    if args.memory_minutes > 0:
        bag = session_path(args.cache, "compressed", args.duration_s)
        loops = max(1, round(args.memory_minutes * 60 / args.duration_s))
        report["long_session"] = {
            "minutes": loops * args.duration_s / 60,
            **end_to_end(bag, args.cache / "out_long", loops=loops, report=True,
                         threads=threads),
        }
    print(json.dumps(report, indent=2))
    if args.json:
        args.json.write_text(json.dumps(report, indent=2) + "\n")
    print_table(report)


def _machine() -> str:
    import platform

    model = "unknown CPU"
    try:
        with open("/proc/cpuinfo") as fh:
            model = next(line.split(":", 1)[1].strip() for line in fh if "model name" in line)
    except (OSError, StopIteration):
        pass
    python = f"{platform.python_implementation()} {platform.python_version()}"
    return f"{model}, {cores()} cores, {python}"


if __name__ == "__main__":
    main()
