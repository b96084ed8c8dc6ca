"""The overlay video: H.264 that decodes back, a frame per frame set, the skeleton on the image."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from gaitlab import skeleton
from gaitlab.analyze import AnalyzeConfig, analyze_session
from gaitlab.analyze.overlay import bgr
from gaitlab.analyze.video import _INFO_BAND_PX as INFO_BAND_PX  # the band above the posture image
from gaitlab.analyze.video import STILLS_FILE, VIDEO_FILE, write_overlay_video
from gaitlab.cli import main
from gaitlab.errors import InputError, OutputError

av = pytest.importorskip("av")


@pytest.fixture(scope="module")
def analysed(short_session: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The 1.5 s simulated session analysed with the shipped models and ``video=True``."""
    out = tmp_path_factory.mktemp("video") / "short.gaitlab"
    config = AnalyzeConfig(video=True, report_formats=("html",))
    analyze_session(short_session, out, config=config, progress=False)
    return out


def _decode(path: Path) -> tuple[object, list[np.ndarray]]:
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        info = {
            "codec": stream.codec_context.name,
            "pix_fmt": stream.codec_context.pix_fmt,
            "rate": float(stream.average_rate),
            "size": (stream.width, stream.height),
        }
        frames = [f.to_ndarray(format="bgr24") for f in container.decode(video=0)]
    return info, frames


def test_video_has_a_frame_per_frame_set_at_the_recording_rate(analysed: Path) -> None:
    run = json.loads((analysed / "run.json").read_text())
    info, frames = _decode(analysed / VIDEO_FILE)
    assert info["codec"] == "h264" and info["pix_fmt"] == "yuv420p"  # plays in browsers
    assert len(frames) == run["frame_sets"]["analysed"] == 45
    assert info["rate"] == pytest.approx(30.0, rel=0.01)  # the simulator's 30 fps
    w, h = info["size"]
    assert w == 640 and h % 2 == 0 and h > 960  # both cameras stacked, the bands around them
    assert run["timings_s"]["video"] > 0
    # the report links the video and shows its stills (inline: the HTML stays one file)
    html = (analysed / "report.html").read_text("utf-8")
    assert f'<a href="{VIDEO_FILE}">' in html
    assert '<img class="stills" src="data:image/jpeg;base64,' in html
    assert (analysed / STILLS_FILE).is_file()


def test_a_frame_shows_the_skeleton_at_the_keypoints(analysed: Path) -> None:
    from gaitlab.pose.thresholds import ConfidenceThresholds

    run = json.loads((analysed / "run.json").read_text())
    drawn = ConfidenceThresholds.from_run(run).for_all_keypoints()  # the analysis's, per keypoint
    kp2d = pd.read_csv(analysed / "keypoints_2d.csv")
    raw = pd.read_csv(analysed / "trajectories_raw.csv")
    _, frames = _decode(analysed / VIDEO_FILE)
    i = 20
    frame = frames[i]
    checked = 0
    for cam_i, cam in enumerate(skeleton.CAMERAS):
        for name in skeleton.KEYPOINTS:
            side = skeleton.keypoint_side(name)
            if side is None or name.endswith(("ankle", "toe")):  # the event rings draw there
                continue
            confident = raw[f"{name}_conf"][i] >= drawn[skeleton.KEYPOINT_INDEX[name]]
            if not (kp2d[f"{cam}_{name}_visible"][i] and confident):
                continue
            u = kp2d[f"{cam}_{name}_u"][i]
            v = kp2d[f"{cam}_{name}_v"][i] + INFO_BAND_PX + 480 * cam_i
            if not (5 <= u < 635):
                continue
            patch = frame[round(v) - 1 : round(v) + 2, round(u) - 1 : round(u) + 2].reshape(-1, 3)
            colour = np.median(patch, axis=0)
            expected = np.array(bgr(skeleton.SIDE_COLOURS[side]), float)
            other = np.array(bgr(skeleton.SIDE_COLOURS["left" if side == "right" else "right"]))
            # H.264 at crf 28 is lossy: the right colour within 45 per channel, and nearer it
            # than the other side's
            assert np.abs(colour - expected).max() < 45, (cam, name, colour, expected)
            assert np.abs(colour - expected).sum() < np.abs(colour - other).sum()
            checked += 1
    assert checked >= 4


def test_reduced_rate_keeps_every_kth_frame_set(analysed: Path, tmp_path: Path) -> None:
    result = write_overlay_video(analysed, out=tmp_path / "slow.mp4", rate_hz=10, progress=False,
                                 truth=False, language="pt")
    info, frames = _decode(result.path)
    assert len(frames) == result.n_frames == 15  # 45 frame sets, every 3rd
    assert info["rate"] == pytest.approx(10.0, rel=0.01)
    assert result.stills_path == tmp_path / STILLS_FILE


def test_bad_input_is_one_line(
    analysed: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(InputError, match="--language must be one of"):
        write_overlay_video(analysed, out=tmp_path / "x.mp4", language="fr")
    with pytest.raises(InputError, match=r"recording .* not found"):
        write_overlay_video(analysed, recording=tmp_path / "gone.bag", out=tmp_path / "x.mp4")
    assert main(["overlay", str(analysed)]) == 2  # the video exists
    assert main(["overlay", str(tmp_path / "none")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        f"error: video {analysed / VIDEO_FILE} exists (pass --overwrite to replace it)",
        f"error: session folder {tmp_path / 'none'} not found",
    ]
    assert not list(tmp_path.iterdir())  # nothing half-written


def test_missing_pyav_is_named(
    analysed: Path, short_session: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import sys

    monkeypatch.setitem(sys.modules, "av", None)
    with pytest.raises(OutputError, match=r"needs PyAV.*gaitlab\[video\]"):
        write_overlay_video(analysed, out=tmp_path / "x.mp4", progress=False)
    with pytest.raises(OutputError, match=r"needs PyAV"):  # before the analysis, not after it
        analyze_session(short_session, tmp_path / "s.gaitlab", config=AnalyzeConfig(video=True),
                        progress=False)
    assert not list(tmp_path.iterdir())


def test_pdf_report_shows_the_stills(analysed: Path, tmp_path: Path) -> None:
    import pypdfium2
    import pypdfium2.raw as pdfium_raw

    from gaitlab.report import write_report

    result = write_report(analysed, out_dir=tmp_path, formats=("pdf",))
    assert result.pdf_path is not None
    doc = pypdfium2.PdfDocument(result.pdf_path)
    try:
        images = sum(
            obj.type == pdfium_raw.FPDF_PAGEOBJ_IMAGE
            for i in range(len(doc)) for obj in doc[i].get_objects()
        )
    finally:
        doc.close()
    assert images == 1  # the stills; the figures are vector
    anonymized = write_report(analysed, out_dir=tmp_path, formats=("html",), anonymize=True)
    assert anonymized.html_path is not None
    html = anonymized.html_path.read_text("utf-8")
    assert "data:image/jpeg" not in html and VIDEO_FILE not in html  # the frames show the patient


@pytest.mark.parametrize("run, raw_time_s, expected", [
    ({"time_origin_ns": "x"}, 0.1, r"run\.json: time_origin_ns must be a number, got 'x'"),
    ({"conf_threshold": [0.1]}, 0.1, r"run\.json: conf_threshold must be a number"),
    ({}, float("nan"), r"trajectories_raw\.csv: time_s must be finite and increasing"),
    ({}, -1.0, r"trajectories_raw\.csv: time_s must be finite and increasing"),
])
def test_a_damaged_session_folder_is_one_line_naming_the_file(
    tmp_path: Path, run: dict, raw_time_s: float, expected: str
) -> None:
    from gaitlab.analyze.video import load_annotations

    pixel_cols = ["time_s", *[c for cam in skeleton.CAMERAS for c in skeleton.pixel_columns(cam)]]
    conf_cols = ["time_s", *[f"{k}_conf" for k in skeleton.KEYPOINTS]]
    pd.DataFrame([[0.0] + [1.0] * (len(pixel_cols) - 1)] * 2, columns=pixel_cols).to_csv(
        tmp_path / "keypoints_2d.csv", index=False)
    pd.DataFrame([[t] + [1.0] * (len(conf_cols) - 1) for t in (0.0, raw_time_s)],
                 columns=conf_cols).to_csv(tmp_path / "trajectories_raw.csv", index=False)
    (tmp_path / "run.json").write_text(json.dumps(run))
    with pytest.raises(InputError, match=expected) as err:
        load_annotations(tmp_path)
    assert "\n" not in str(err.value)


def test_run_json_options_that_cannot_be_read_back_are_one_line(tmp_path: Path) -> None:
    bag = tmp_path / "s.bag"
    bag.write_bytes(b"")
    folder = tmp_path / "s.gaitlab"
    folder.mkdir()
    (folder / "run.json").write_text(json.dumps(
        {"session": {"path": str(bag)}, "config": {"calibration": 5}}))
    with pytest.raises(InputError, match=r"run\.json: its options cannot be read back") as err:
        write_overlay_video(folder, out=tmp_path / "x.mp4", progress=False)
    assert "\n" not in str(err.value) and not (tmp_path / "x.mp4").exists()


def test_the_video_never_replaces_a_folder(analysed: Path, tmp_path: Path) -> None:
    folder = tmp_path / "videos"
    folder.mkdir()
    (folder / "kept.mp4").write_bytes(b"a user's file")
    with pytest.raises(OutputError, match="is a folder: give a file name"):
        write_overlay_video(analysed, out=folder, overwrite=True, progress=False)
    assert (folder / "kept.mp4").read_bytes() == b"a user's file"


@pytest.mark.parametrize("options, expected", [
    ({"crf": 52}, r"--crf must be an integer from 0 to 51"),
    ({"crf": 23.5}, r"--crf must be an integer from 0 to 51"),
    ({"preset": "quick"}, r"preset must be one of ultrafast, .*, got 'quick'"),
])
def test_encoder_options_out_of_range_are_one_line_before_encoding(
    analysed: Path, tmp_path: Path, options: dict, expected: str
) -> None:
    with pytest.raises(InputError, match=expected):
        write_overlay_video(analysed, out=tmp_path / "x.mp4", progress=False, **options)
    assert not list(tmp_path.iterdir())


def test_a_bug_in_the_drawing_surfaces_as_itself_and_leaves_nothing(
    analysed: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Only PyAV's errors become "cannot write the video": a fault in gaitlab's own drawing is
    a bug and must say so (it was reported as a write failure)."""
    from gaitlab.analyze import video

    def broken(*args: object, **kwargs: object) -> None:
        raise KeyError("planted in compose_frame")

    monkeypatch.setattr(video, "compose_frame", broken)
    with pytest.raises(KeyError, match="planted"):
        write_overlay_video(analysed, out=tmp_path / "x.mp4", progress=False, truth=False)
    assert not list(tmp_path.iterdir())


def test_stills_show_valid_cycles_in_words_readable_on_paper(analysed: Path) -> None:
    import cv2

    from gaitlab.analyze import video
    from gaitlab.report.render import PRINT_TEXT_WIDTH_PT

    ann = video.load_annotations(analysed)
    n = len(ann.stamp_ns)
    for step in (1, 3):
        rows = video._still_rows(ann, n, step=step)
        assert rows and all(r % step == 0 and 0 <= r < n for r in rows)  # frames it draws
    valid_starts = ann.cycle_start_s[ann.cycle_valid]
    if len(valid_starts) >= video.N_STILLS:  # each still just after a valid cycle's heel strike
        times = ann.time_s[video._still_rows(ann, n)]
        assert all(np.min(np.abs(t - valid_starts - 0.05)) < 0.15 for t in times)
    stills = cv2.imread(str(analysed / STILLS_FILE))
    assert stills.shape[1] == video.N_STILLS * video.STILL_WIDTH_PX
    # the report prints the strip across the text width: the stills' words in points on paper,
    # the words drawn on a frame as wide as the video's, then the frame scaled to its tile
    info, _frames = _decode(analysed / VIDEO_FILE)
    frame_w = info["size"][0]  # type: ignore[index]
    em_px = video._TEXT_PX * video.STILL_TEXT_SCALE * video.STILL_WIDTH_PX / frame_w
    assert em_px * PRINT_TEXT_WIDTH_PT / stills.shape[1] >= 6.0


def test_a_long_legend_entry_wraps_inside_the_band() -> None:
    from gaitlab.analyze import video
    from gaitlab.pose.thresholds import ConfidenceThresholds
    from gaitlab.report.i18n import use_language

    text = video._Text(round(video._TEXT_PX * video.STILL_TEXT_SCALE))
    with use_language("pt"):
        band = video._legend_band(640, ConfidenceThresholds.uniform(0.1, "user"), text, truth=True)
        pieces = [p for c, label in [(None, "ring: heel strike (heel), toe off (toe) " * 3)]
                  for p in video._wrapped(c, label, text, 600)]
    assert band.shape[1] == 640 and band.shape[0] % text.px(video._LEGEND_BAND_PX) == 0
    assert len(pieces) > 1 and all(text.width(p[1]) <= 600 for p in pieces)
