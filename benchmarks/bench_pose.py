"""Benchmark of the pose models: latency per stage at batch 1, batched throughput, int8.

Usage::

    python benchmarks/bench_pose.py [--models DIR] [--data TEST_CACHES...] [--int8]

- latency (median of ``--repeats`` runs) at batch 1 on ONE thread: pre-processing of a frame
  set, the 2D-Stage, depth sampling + lifter features, the 3D-Stage, and their sum;
- throughput of the 2D-Stage at batch 16 on 1 and 2 threads;
- with ``--int8``: static int8 quantisation of the 2D-Stage (QDQ, per-channel, calibrated on
  ``--data`` frames), its latency and, with ``--data``, the change in MPJPE_2D;
- with ``--peer MODEL.onnx``: a single-image peer pose model (e.g. BlazePose Full, input
  (1, 256, 256, 3)) timed in the same run, on one thread at batch 1, run twice as a frame set of
  two cameras needs, and the ratio of gaitlab's two stages to it.

Prints a Markdown table; ``--json`` writes the numbers too. Targets: both stages ≤ 10 ms per frame
set at batch 1 on one thread, and at most a third of the peer's two runs
(``both_stages_over_peer_x2`` ≤ 0.33).
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np
import onnxruntime as ort

from gaitlab.calibration import default_rig
from gaitlab.pose.keypoints import lifter_features, sample_depth
from gaitlab.pose.onnx import DEFAULT_MODEL_DIR, POSE2D_FILE, PoseEstimator
from gaitlab.pose.preprocess import model_to_camera_px, preprocess_frame_set
from gaitlab.timing import median_ms


def session(path: Path, threads: int) -> ort.InferenceSession:
    o = ort.SessionOptions()
    o.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    o.intra_op_num_threads = threads
    o.inter_op_num_threads = 1
    o.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    return ort.InferenceSession(str(path), o, providers=["CPUExecutionProvider"])


def load_frames(roots: list[Path], limit: int) -> dict[str, np.ndarray]:
    from gaitlab.train.dataset import PoseDataset

    data = PoseDataset(roots)
    idx = np.unique(np.linspace(0, len(data) - 1, min(limit, len(data))).round().astype(int))
    return {
        "x": np.asarray(data.inputs[idx], dtype=np.float32),
        "uv_model": data.uv_model_px[idx],
        "visible": data.visible[idx],
    }


def quantize_int8(src: Path, dst: Path, calib: np.ndarray) -> None:
    from onnxruntime.quantization import (
        CalibrationDataReader,
        QuantFormat,
        QuantType,
        quantize_static,
    )
    from onnxruntime.quantization.shape_inference import quant_pre_process

    class Reader(CalibrationDataReader):
        def __init__(self) -> None:
            self.items = iter([{"input": calib[i : i + 1]} for i in range(len(calib))])

        def get_next(self):
            return next(self.items, None)

    pre = dst.with_suffix(".pre.onnx")
    quant_pre_process(str(src), str(pre))
    # Only the convolutions: the soft-argmax (softmax and sums) must stay in float.
    quantize_static(
        str(pre),
        str(dst),
        Reader(),
        quant_format=QuantFormat.QDQ,
        per_channel=True,
        activation_type=QuantType.QUInt8,
        weight_type=QuantType.QInt8,
        op_types_to_quantize=["Conv"],
    )


def time_peer(path: Path, *, repeats: int, both_stages_ms: float) -> dict[str, float]:
    """One run of a peer model at batch 1 on one thread, twice that, and gaitlab's ratio to it."""
    peer = session(path, 1)
    inp = peer.get_inputs()[0]
    shape = [d if isinstance(d, int) else 1 for d in inp.shape]
    x = np.random.default_rng(1).random(shape, dtype=np.float32)
    ms = median_ms(lambda: peer.run(None, {inp.name: x}), repeats=repeats, warmup=5)
    return {
        "peer_ms": ms,
        "peer_x2_ms": 2 * ms,
        "both_stages_over_peer_x2": both_stages_ms / (2 * ms),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--models", type=Path, default=DEFAULT_MODEL_DIR)
    ap.add_argument("--data", type=Path, nargs="*", default=[])
    ap.add_argument("--repeats", type=int, default=100)
    ap.add_argument("--int8", action="store_true")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--peer", type=Path, help="a peer ONNX pose model to time beside gaitlab")
    args = ap.parse_args()

    est = PoseEstimator(args.models, threads=1)
    rng = np.random.default_rng(0)
    color = rng.integers(0, 256, (480, 640, 3), dtype=np.uint8)
    depth = rng.integers(400, 4000, (480, 640)).astype(np.uint16)
    frames = load_frames(args.data, 200) if args.data else None
    x1 = frames["x"][:1] if frames else preprocess_frame_set(color, depth, color, depth)[None]
    rig = default_rig()
    uv_model, _ = est.infer_2d(x1)
    uv_cam, cam = model_to_camera_px(uv_model)
    d1 = (depth[None], depth[None])

    def features():
        dm, _ = sample_depth(d1, uv_cam, cam, window_px=est.depth_window_px)
        feats = lifter_features(uv_cam, cam, dm, rig, depth_range_m=est.contract.depth_range_m)
        return est.lifter_input(feats, rig)

    f1 = features()
    res: dict[str, float] = {
        "preprocess_ms": median_ms(
            lambda: preprocess_frame_set(color, depth, color, depth),
            repeats=args.repeats,
            warmup=5,
        ),
        "pose2d_ms": median_ms(lambda: est.infer_2d(x1), repeats=args.repeats, warmup=5),
        "depth_features_ms": median_ms(features, repeats=args.repeats, warmup=5),
        "lift3d_ms": median_ms(lambda: est.lift(f1), repeats=args.repeats, warmup=5),
    }
    res["both_stages_ms"] = res["pose2d_ms"] + res["depth_features_ms"] + res["lift3d_ms"]
    res["total_ms"] = res["both_stages_ms"] + res["preprocess_ms"]
    xb = np.repeat(x1, 16, axis=0)
    for threads in (1, 2):
        s = session(args.models / POSE2D_FILE, threads)
        ms = median_ms(
            lambda s=s: s.run(None, {"input": xb}), repeats=max(5, args.repeats // 10), warmup=5
        )
        res[f"pose2d_batch16_{threads}thread_samples_per_s"] = 16 / (ms / 1000)
    # a recording of 1,024 frame sets at 30 fps, lifted at once as analyze does (windows too)
    fb, tb = np.repeat(f1, 1024, axis=0), np.arange(1024) / 30.0
    ms = median_ms(lambda: est.lift(fb, time_s=tb), repeats=20, warmup=5)
    res["lift3d_batch1024_samples_per_s"] = 1024 / (ms / 1000)

    if args.peer:
        res.update(time_peer(args.peer, repeats=args.repeats, both_stages_ms=res["both_stages_ms"]))

    if args.int8:
        calib = frames["x"][:64] if frames else np.repeat(x1, 8, axis=0)
        with tempfile.TemporaryDirectory() as tmp:
            q = Path(tmp) / "pose2d_int8.onnx"
            quantize_int8(args.models / POSE2D_FILE, q, calib)
            sq = session(q, 1)
            res["pose2d_int8_ms"] = median_ms(
                lambda: sq.run(None, {"input": x1}), repeats=args.repeats, warmup=5
            )
            if frames:
                s1 = session(args.models / POSE2D_FILE, 1)
                vis = frames["visible"]
                errs = {}
                for name, sess in (("fp32", s1), ("int8", sq)):
                    uv = np.concatenate(
                        [
                            sess.run(["keypoints_uv"], {"input": frames["x"][i : i + 16]})[0]
                            for i in range(0, len(frames["x"]), 16)
                        ]
                    )
                    e = np.linalg.norm(uv - np.nan_to_num(frames["uv_model"]), axis=-1)
                    errs[name] = float(e[vis].mean())
                res["mpjpe_2d_fp32_px"] = errs["fp32"]
                res["mpjpe_2d_int8_px"] = errs["int8"]

    print("| measure | value |\n|---|---|")
    for k, v in res.items():
        print(f"| {k} | {v:.3f} |")
    if args.json:
        args.json.write_text(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
