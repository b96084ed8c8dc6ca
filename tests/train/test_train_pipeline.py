"""A tiny model trains on a tiny simulated set, resumes deterministically, exports, and
onnxruntime reproduces torch; evaluation writes the paper's table and box plots."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from gaitlab.cli import main
from gaitlab.pose.keypoints import soft_argmax
from gaitlab.pose.onnx import PoseEstimator
from gaitlab.simulate.scenario import Scenario
from gaitlab.simulate.session import simulate_session
from gaitlab.skeleton import CAMERA_KEYPOINTS, POSE_KEYPOINTS
from gaitlab.train.dataset import PoseDataset, cache_simulated_session, load_session_cache
from gaitlab.train.evaluate import evaluate_models
from gaitlab.train.export import export_lifter, export_pose2d, parity_2d, parity_3d
from gaitlab.train.loop import RunConfig, StageConfig, run_training, train_pose2d
from gaitlab.train.models import Lifter3DConfig, Pose2DConfig, soft_argmax_2d

TINY = RunConfig(
    pose2d=Pose2DConfig(
        width=0.25, depth=0.5, aspp_channels=8, decoder_channels=8, refine_channels=8
    ),
    lift3d=Lifter3DConfig(hidden=32, blocks=1),
    stage2d=StageConfig(steps=3, batch_size=4, log_every=1, seed=7),
    stage3d=StageConfig(steps=20, batch_size=8, log_every=1, seed=7),
    # a 3-step 2D-Stage puts keypoints off the body, where there is no depth: no limit, so the
    # evaluation below has 3D figures to check
    lifter_max_missing_depth_fraction=1.0,
)


@pytest.fixture(scope="module")
def sim_cache(tmp_path_factory):
    root = tmp_path_factory.mktemp("sim")
    bag = root / "s.bag"
    simulate_session(
        bag, Scenario(seed=11, duration_s=1.2, fps=10.0, speed_m_s=0.5), workers=1, progress=False
    )
    return cache_simulated_session(bag, root / "cache" / "s", rate_hz=10.0)


def test_cache_of_simulated_session(sim_cache):
    c = load_session_cache(sim_cache)
    assert c.n_frames == 12
    assert c["inputs.npy"].shape == (12, 2, 224, 128)
    vis, cam = c["visible.npy"], c["camera_index.npy"]
    uv = c["keypoints_2d_px.npy"]
    # Every keypoint inside its camera's image has a target, hidden or not; visible ones do.
    target = np.isfinite(uv).all(axis=-1)
    assert target[vis].all() and (target & ~vis).any()
    inside = ((uv[..., 0] >= -0.5) & (uv[..., 0] < 639.5) & (uv[..., 1] >= -0.5)
              & (uv[..., 1] < 479.5))
    assert np.array_equal(target, inside)
    assert (cam[vis] == 1).any() and (cam[vis] == 0).any()
    gait_parts = [POSE_KEYPOINTS.index(name) for name in CAMERA_KEYPOINTS["gait_camera"]]
    assert (cam[:, gait_parts] == 1).all() and (np.delete(cam, gait_parts, axis=1) == 0).all()
    assert np.all(np.diff(c["time_s.npy"]) > 0.09)  # 10 Hz
    assert c.info["kind"] == "simulated" and c.info["subject"] == "sim-seed11"


def test_torch_soft_argmax_matches_numpy_reference():
    logits = torch.randn(2, 17, 20, 12) * 3
    uv, conf = soft_argmax_2d(logits)
    ref_uv, ref_conf = soft_argmax(logits.numpy())
    np.testing.assert_allclose(uv.numpy(), ref_uv, atol=1e-4)
    np.testing.assert_allclose(conf.numpy(), ref_conf, atol=1e-6)


def test_tiny_training_resumes_deterministically(sim_cache, tmp_path):
    torch.set_num_threads(1)
    data = PoseDataset([sim_cache])
    straight = train_pose2d(data, tmp_path / "a", config=TINY)
    first = json.loads((tmp_path / "a" / "progress.jsonl").read_text().splitlines()[0])
    assert np.isfinite(first["loss"]) and first["l1_px"] > 0 and first["eta_s"] >= 0
    train_pose2d(data, tmp_path / "b", config=TINY, stop_at_step=2)  # interrupted …
    assert torch.load(tmp_path / "b" / "pose2d.pt", weights_only=False)["step"] == 2
    resumed = train_pose2d(data, tmp_path / "b", config=TINY)  # … and resumed to the end
    assert torch.load(tmp_path / "b" / "pose2d.pt", weights_only=False)["step"] == 3
    want = straight.state_dict()
    for k, v in resumed.state_dict().items():
        torch.testing.assert_close(v, want[k], rtol=0, atol=1e-6, msg=k)
    other = train_pose2d(
        data,
        tmp_path / "c",
        config=RunConfig(
            **{**TINY.__dict__, "stage2d": StageConfig(**{**TINY.stage2d.__dict__, "seed": 8})}
        ),
    )
    assert any(not torch.equal(v, want[k]) for k, v in other.state_dict().items())


def test_a_finished_stage_loaded_on_other_data_keeps_its_checkpoint(sim_cache, tmp_path):
    """Retraining only the 3D-Stage on other data must not relabel the 2D-Stage's training."""
    torch.set_num_threads(1)
    train_pose2d(PoseDataset([sim_cache]), tmp_path, config=TINY)
    before = (tmp_path / "pose2d.pt").read_bytes()
    fewer = PoseDataset([sim_cache])
    fewer.describe = lambda: "another training set"  # type: ignore[method-assign]
    train_pose2d(fewer, tmp_path, config=TINY)
    assert (tmp_path / "pose2d.pt").read_bytes() == before


def test_tiny_run_exports_and_onnx_matches_torch(sim_cache, tmp_path):
    torch.set_num_threads(1)
    result = run_training([sim_cache], tmp_path / "run", config=TINY)
    assert result["finished"] and result["samples_2d"] == 12
    models = tmp_path / "run" / "models"
    est = PoseEstimator(models)
    assert est.contract.pose2d.training_data.startswith("1 sessions (simulated)")
    assert est.contract.pose2d.git_hash
    assert est.contract.lift3d.extra["max_missing_depth_fraction"] == "1.0"
    from gaitlab.train.loop import load_lifter, load_pose2d

    pose2d = load_pose2d(tmp_path / "run" / "pose2d.pt")
    lifter = load_lifter(tmp_path / "run" / "lift3d.pt")
    x = np.asarray(load_session_cache(sim_cache)["inputs.npy"][:3], dtype=np.float32)
    diffs = parity_2d(pose2d, models / "pose2d.onnx", x)
    assert diffs["keypoints_uv"] < 1e-3  # px
    assert diffs["keypoint_conf"] < 1e-5 and diffs["keypoint_heatmaps"] < 1e-5
    assert (
        parity_3d(
            lifter,
            models / "lift3d.onnx",
            np.random.default_rng(0).normal(size=(4, 119)).astype(np.float32),
        )
        < 1e-5
    )
    # re-export is stable
    export_pose2d(pose2d, tmp_path / "again.onnx", training_data="t")
    export_lifter(lifter, tmp_path / "again3d.onnx", training_data="t")
    ev = evaluate_models(models, [sim_cache], out_dir=tmp_path / "eval", latency_repeats=2)
    assert set(ev.rows) == {
        "default model",
        "Projection_Raw",
        "GT 2D + 3D-Stage",
        "image removed",
        "depth removed",
    }
    assert ev.rows["default model"]["mpjpe_mm"] > 0
    for name in ("results.md", "results.json", "boxplot_2d.png", "boxplot_3d.png"):
        assert (tmp_path / "eval" / name).stat().st_size > 100
    assert ev.latency_ms["pose2d"] > 0 and ev.parameters["pose2d"] > 1000


def test_cli_train_tiny_and_evaluate(sim_cache, tmp_path, capsys):
    code = main(
        [
            "train",
            str(sim_cache.parent),
            "--run",
            str(tmp_path / "r"),
            "--tiny",
            "--steps-2d",
            "2",
            "--steps-3d",
            "5",
            "--batch-size",
            "2",
            "--threads",
            "1",
        ]
    )
    assert code == 0
    assert (tmp_path / "r" / "models" / "pose2d.onnx").is_file()
    code = main(
        [
            "evaluate",
            str(sim_cache),
            "--models",
            str(tmp_path / "r" / "models"),
            "--max-frames",
            "4",
        ]
    )
    out = capsys.readouterr().out
    assert code == 0 and "| default model |" in out and "Projection_Raw" in out


def test_confidence_threshold_is_fitted_and_read_from_the_contract(sim_cache, tiny_models,
                                                                   tmp_path):
    import shutil

    from gaitlab.errors import DatasetError
    from gaitlab.train.calibrate import fit_conf_threshold, write_conf_threshold

    models = tmp_path / "models"
    shutil.copytree(tiny_models, models)
    fit = fit_conf_threshold(models, [sim_cache], max_frames=12)
    assert 0.0 <= fit["conf_threshold"] <= 1.0
    assert fit["conf_threshold"] == max(fit["by_error"], fit["by_empty_view"])
    assert fit["empty_view_kept_pct"] <= 1.0 + 1e-9  # ≤ 1 % of empty-view keypoints survive
    assert fit["frames"] == 12
    if not fit["error_limit_met"]:  # the untrained tiny model's confidence predicts nothing
        with pytest.raises(DatasetError, match="no confidence threshold keeps 95 %"):
            write_conf_threshold(models / "pose2d.onnx", fit)
        fit = {**fit, "error_limit_met": True}
    write_conf_threshold(models / "pose2d.onnx", fit)
    est = PoseEstimator(models)
    assert float(est.contract.pose2d.extra["conf_threshold"]) == fit["conf_threshold"]
    assert "empty views" in est.contract.pose2d.extra["conf_threshold_fit"]
    # Per-keypoint thresholds: in the contract, used unless a threshold is asked for.
    from gaitlab.skeleton import POSE_KEYPOINTS as NAMES

    assert sorted(fit["per_keypoint"]) == sorted(NAMES)
    assert set(fit["uninformative"]) <= set(NAMES)
    assert est.thresholds.source == "contract per keypoint"
    np.testing.assert_allclose(est.thresholds.array,
                               [fit["per_keypoint"][k] for k in NAMES], atol=1e-4)
    asked = PoseEstimator(models, conf_threshold=0.3).thresholds
    assert asked.single == 0.3 and asked.source == "user"


def test_fit_conf_threshold_example_runs(sim_cache, tiny_models, capsys):
    from support.examples import load_example

    module = load_example("fit_conf_threshold")
    assert module.main(["x", str(tiny_models), str(sim_cache), "--dry-run"]) == 0
    assert '"conf_threshold"' in capsys.readouterr().out
    assert module.main(["x"]) == 2
    capsys.readouterr()
    assert module.main(["x", str(tiny_models), str(sim_cache.parent / "no-such-split")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1
