"""The report, the history page and the batch index in Portuguese, Spanish and English."""

from __future__ import annotations

import gettext
import io
import re
from pathlib import Path

import pandas as pd
import pypdfium2
import pytest
from support.report_fixtures import write_session

from gaitlab.batch.index_html import render_index_html
from gaitlab.cli import main
from gaitlab.errors import InputError
from gaitlab.report import write_report
from gaitlab.report.catalogue import extract, po_path, read_po
from gaitlab.report.i18n import (
    LANGUAGES,
    _,
    default_language,
    format_date,
    resolve_language,
    use_language,
)
from gaitlab.report.keytable import fmt

TRANSLATED = [lang for lang in LANGUAGES if lang != "en"]
_PLACEHOLDER = re.compile(r"%\([a-z_]+\)[sd]|\{[a-z_]+\}")


@pytest.fixture(scope="module")
def session_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_session(tmp_path_factory.mktemp("i18n") / "session", n_cycles=8, seed=4)


@pytest.mark.parametrize("language", TRANSLATED)
def test_every_message_has_a_translation(language: str) -> None:
    catalog = read_po(language)
    missing, bad_placeholders = [], []
    for message in extract():
        if not message.id:
            continue
        found = catalog.get(message.id)
        strings = [] if found is None else (
            list(found.string) if isinstance(found.string, tuple) else [found.string]
        )
        if found is None or found.fuzzy or not strings or not all(strings):
            missing.append(message.id)
            continue
        ids = message.id if isinstance(message.id, tuple) else (message.id,)
        wanted = sorted(set(_PLACEHOLDER.findall(ids[-1])))
        if any(sorted(set(_PLACEHOLDER.findall(s))) != wanted for s in strings):
            bad_placeholders.append(message.id)
    assert not missing, f"{len(missing)} message(s) without a {language} translation: {missing}"
    assert not bad_placeholders, f"placeholders differ in {language}: {bad_placeholders}"


@pytest.mark.parametrize("language", TRANSLATED)
def test_compiled_catalogue_matches_its_po(language: str) -> None:
    from babel.messages.mofile import write_mo

    buf = io.BytesIO()
    write_mo(buf, read_po(language), use_fuzzy=False)
    buf.seek(0)
    fresh = gettext.GNUTranslations(buf)
    with po_path(language).with_suffix(".mo").open("rb") as fh:
        shipped = gettext.GNUTranslations(fh)
    # python -m gaitlab.report.catalogue compile refreshes a stale .mo
    assert shipped._catalog == fresh._catalog  # type: ignore[attr-defined]


def test_language_from_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    for var in ("LANGUAGE", "LC_ALL", "LC_MESSAGES", "LANG"):
        monkeypatch.delenv(var, raising=False)
    assert default_language() == "en"
    monkeypatch.setenv("LANG", "pt_PT.UTF-8")
    assert default_language() == "pt" and resolve_language(None) == "pt"
    monkeypatch.setenv("LC_ALL", "fr_FR.UTF-8")  # set, and not a language gaitlab speaks
    assert default_language() == "en"
    monkeypatch.setenv("LANGUAGE", "es:en")
    assert default_language() == "es"
    assert resolve_language("pt-BR") == "pt" and resolve_language("ES") == "es"
    with pytest.raises(InputError, match=r"^--language must be one of en, pt, es, got 'fr'$"):
        resolve_language("fr")


def test_numbers_and_dates_by_language() -> None:
    assert fmt(-1.25, 1) == "−1.2" and fmt(None, 1) == "n/a"
    with use_language("pt"):
        assert fmt(-1.25, 1) == "−1,2" and fmt(0.5, 2, signed=True) == "+0,50"
        assert format_date("2026-03-04") == "4 de março de 2026"
        assert _("Step length") == "Comprimento do passo" and _("Cadence") == "Cadência"
    with use_language("es"):
        assert fmt(12.345, 2) == "12,35" and fmt(None, 1) == "n/d"
        assert format_date("2026-03-04") == "4 de marzo de 2026"
        assert _("Step length") == "Longitud del paso" and _("Stance") == "Apoyo"
    assert format_date("next Tuesday") == "next Tuesday"  # what the user typed, kept
    assert _("Step length") == "Step length"  # back in English outside the block


def _pdf_text(path: Path) -> str:
    doc = pypdfium2.PdfDocument(path)
    try:
        return "\n".join(doc[i].get_textpage().get_text_range() for i in range(len(doc)))
    finally:
        doc.close()


def test_portuguese_pdf_has_its_accents_and_decimal_commas(
    session_dir: Path, tmp_path: Path
) -> None:
    result = write_report(session_dir, out_dir=tmp_path, language="pt", norms="schwartz2008-free")
    assert result.pdf_path is not None and result.html_path is not None
    text = _pdf_text(result.pdf_path)
    flat = re.sub(r"\s+", " ", text)  # a table cell may break a label over lines
    for phrase in ("Relatório de análise da marcha", "Cadência", "Comprimento do passo",
                   "Largura do passo", "Amplitude de movimento do joelho",
                   "Inclinação do tronco", "Qualidade dos dados", "página"):
        assert phrase in flat, phrase
    # the key table's cadence, as cycles.csv gives it, with a decimal comma
    cycles = pd.read_csv(session_dir / "cycles.csv")
    cadence = cycles.loc[cycles["valid"], "cadence_steps_per_min"].mean()
    assert f"{cadence:.1f}".replace(".", ",") in text
    html = result.html_path.read_text("utf-8")
    assert '<html lang="pt">' in html and "30 de novembro de 2026" in html
    assert "Step length" not in html and "Stance" not in html  # nothing left in English


def test_spanish_report_and_one_line_error(session_dir: Path, tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    result = write_report(session_dir, out_dir=tmp_path, language="es", formats=("html",))
    assert result.html_path is not None
    html = result.html_path.read_text("utf-8")
    for phrase in ("Informe de análisis de la marcha", "Longitud del paso", "Fase de oscilación",
                   "Anchura del paso", "Rango de movimiento de la rodilla"):
        assert phrase in html, phrase
    assert main(["report", str(session_dir), "--out", str(tmp_path / "x"), "--language", "fr"]) == 2
    assert capsys.readouterr().err.strip() == (
        "error: --language must be one of en, pt, es, got 'fr'"
    )
    assert not (tmp_path / "x").exists()


def test_batch_index_speaks_the_language() -> None:
    html = render_index_html([], language="pt")
    assert '<html lang="pt">' in html and "Ainda não há sessões analisadas." in html
    assert "0 sessões analisadas, 0 doentes" in html
    html = render_index_html([], language="es")
    assert "Aún no hay sesiones analizadas." in html and "0 sesiones analizadas" in html
    assert "No analysed session yet." in render_index_html([], language="en")


def test_history_trend_ticks_have_the_languages_decimals(tmp_path: Path) -> None:
    from support.batch import cycles_table, write_session_folder

    from gaitlab.batch.history import rebuild_index
    from gaitlab.batch.history_report import write_history_report

    out = tmp_path / "out"
    for date, speed in (("2026-01-05", 0.50), ("2026-01-12", 0.62)):
        write_session_folder(
            out / "sessions" / f"P1/{date}",
            cycles=cycles_table(speed=speed, seed=1),
            run={"input_sha256": "0" * 64, "config_fingerprint": "f" * 64, "models": [],
                 "session": {"patient_id": "P1", "session_date": date}},
        )
    assert rebuild_index(out) == (2, [])
    ticks = {}
    for language in ("pt", "en"):
        html = write_history_report(out, "P1", tmp_path / f"{language}.html",
                                    language=language).read_text("utf-8")
        svgs = re.findall(r"<svg.*?</svg>", html, flags=re.DOTALL)
        assert svgs
        # the walking speed's axis (m/s, 0.50 to 0.62) is numbered in tenths or hundredths
        ticks[language] = re.findall(r">\s*(\d[.,]\d+)\s*<", "".join(svgs))
    assert ticks["pt"] and all("," in t and "." not in t for t in ticks["pt"])
    assert ticks["en"] and all("." in t for t in ticks["en"])


def test_recorded_reasons_and_sources_are_shown_in_the_reports_language() -> None:
    # cycles.csv keeps the metrics engine's English; the report translates what it knows
    from gaitlab.report.i18n import use_language
    from gaitlab.report.recorded import reason_text, speed_source_text

    recorded = "too long (1.42 s vs median 1.10 s); no left toe off; missing data (40 % of frames)"
    with use_language("pt"):
        assert reason_text(recorded) == (
            "demasiado longo (1,42 s face à mediana de 1,10 s); sem saída dos dedos do lado "
            "esquerdo; dados em falta (40 % das imagens)")
        assert speed_source_text("odometry") == "odometria do andarilho"
    with use_language("es"):
        assert reason_text("right toe off before the left heel strike") == (
            "despegue de dedos del lado derecho antes del contacto de talón del lado izquierdo")
    with use_language("es"):
        from gaitlab.report.recorded import warning_text

        assert warning_text("1 of 33 cycles invalid: too short (0.80 s vs median 1.10 s) | "
                            "no right heel strike") == (
            "1 de 33 ciclos no válidos: demasiado corto (0,80 s frente a la mediana de 1,10 s)"
            " | sin contacto de talón del lado derecho")
        assert warning_text("odd warning") == "odd warning"
    with use_language("en"):
        assert reason_text(recorded) == recorded  # English as recorded
        assert reason_text("a reason from elsewhere") == "a reason from elsewhere"


#: Warnings as analyze records them in run.json (copied from analysed sessions' records).
RECORDED_WARNINGS = (
    "12 % of frames lie in gaps longer than 0.25 s of the pelvis or the feet; cycles there are "
    "not measured",
    "gait metrics: s9800.bag: 0 valid gait cycles (15 found from 18 heel strikes); at least 2 "
    "are needed for a summary",
    "legs only: the pelvis and hips are never seen; the events, heading and speed rest on the "
    "knees' midpoint averaged over 1.5 s instead (the trunk's angles only where the pelvis is "
    "seen)",
    "legs only: the pelvis is missing, or more than 20 cm off its place over the knees, in 31 % "
    "of the frames that show the knees; the events, heading and speed rest on the knees' "
    "midpoint averaged over 1.5 s instead (the trunk's angles only where the pelvis is seen)",
    "rig self-check: the gait_camera is not where its calibration (bag) puts it — height "
    "0.451 m vs floor 0.402 m (+4.9 cm); pitch -40.5° vs floor -44.0° (-3.5°) (tolerance 3 cm "
    "/ 2°); the camera may have been knocked or re-mounted: recalibrate (gaitlab calibrate)",
    "recording cut short: visit2.bag could not be read as written (Bag index looks damaged); "
    "310 complete messages were recovered by reading it front to back, up to 7.75 s after its "
    "first message — the session ends there",
    "the left ankle is at the top edge of the gait camera's image in 27 % of the frame sets "
    "(beyond it in swing: a tall subject or a steep mounting); the knee and ankle angles leave "
    "those frame sets out",
    "the right foot's 3D position lies 67 px (median) from the points the gait camera saw it at: "
    "the step lengths, their symmetry index and the ankle angle of that side are not reliable",
)


def test_a_3d_foot_off_its_2d_points_is_measured_and_warned() -> None:
    import numpy as np

    from gaitlab import skeleton
    from gaitlab.analyze.pipeline import FEET_OFF_2D_PX, _warn_feet_off, feet_off_their_2d_px
    from gaitlab.calibration import default_rig
    from gaitlab.pose.stream import PoseTrack

    rig, n, k = default_rig(), 20, skeleton.N_KEYPOINTS
    kp = np.full((n, k, 3), np.nan)
    feet = {"l_ankle": [-0.75, 0.12, 0.1], "l_toe": [-0.6, 0.12, 0.03],
            "r_ankle": [-0.75, -0.12, 0.1], "r_toe": [-0.6, -0.12, 0.03]}
    for name, p in feet.items():
        kp[:, skeleton.KEYPOINT_INDEX[name]] = p
    uv = rig.gait.project_walker(kp)
    uv[:, skeleton.KEYPOINT_INDEX["r_toe"], 0] += FEET_OFF_2D_PX + 15.0  # lifted 40 px off its 2D
    cam = np.ones((n, k), dtype=np.int8)
    cam[: n // 2, skeleton.KEYPOINT_INDEX["l_toe"]] = 0  # found in the other image: not judged
    track = PoseTrack(time_ns=np.arange(n), keypoints_walker_m=kp, conf=np.ones((n, k)),
                      uv_px=uv, camera_index=cam)
    off = feet_off_their_2d_px(track, rig)
    assert off["r_toe"] == pytest.approx(FEET_OFF_2D_PX + 15.0)
    assert max(off["l_ankle"], off["l_toe"], off["r_ankle"]) < 1e-6
    warnings: list[str] = []
    _warn_feet_off(off, warnings=warnings)
    assert warnings == [RECORDED_WARNINGS[-1].replace("67 px", "40 px")]
    warnings.clear()
    _warn_feet_off({name: float("nan") for name in off}, warnings=warnings)  # no foot in view
    assert warnings == []


def test_the_unseen_ankle_warning_is_the_one_the_report_knows() -> None:
    import numpy as np

    from gaitlab import skeleton
    from gaitlab.analyze.pipeline import _warn_unseen

    unseen = np.zeros((100, skeleton.N_KEYPOINTS), dtype=bool)
    unseen[:27, skeleton.KEYPOINT_INDEX["l_ankle"]] = True
    unseen[:1, skeleton.KEYPOINT_INDEX["r_ankle"]] = True  # 1 %: warned too
    warnings: list[str] = []
    _warn_unseen(unseen, warnings=warnings)
    assert warnings[0] == RECORDED_WARNINGS[-2] and warnings[1].startswith("the right ankle")
    warnings.clear()
    _warn_unseen(unseen[1:], warnings=warnings)  # under 1 % of the right's: not warned
    assert len(warnings) == 1


@pytest.mark.parametrize("recorded", RECORDED_WARNINGS)
def test_recorded_warnings_are_shown_in_the_reports_language(recorded: str) -> None:
    from gaitlab.report.i18n import use_language
    from gaitlab.report.recorded import warning_text

    with use_language("en"):  # the message reproduces the engine's words (the camera named)
        assert warning_text(recorded) == recorded.replace(
            "the gait_camera is", "the gait (lower) camera is"
        )
    for language, words in (("pt", ("the ", " of ", "frames", "vs floor")),
                            ("es", ("the ", " of ", "frames", "vs floor"))):
        with use_language(language):
            shown = warning_text(recorded)
        assert shown != recorded
        assert not any(w in shown for w in words), shown
    with use_language("pt"):
        assert "0,451 m" in warning_text(RECORDED_WARNINGS[4])  # the language's decimals


def test_filter_calibration_and_training_records_are_shown_in_the_reports_language() -> None:
    from gaitlab.report.i18n import use_language
    from gaitlab.report.recorded import calibration_text, filter_text, training_data_text

    lowpass = {"name": "butterworth_zero_phase", "cutoff_hz": 6.0, "order": 4, "max_gap_s": 0.25}
    rig = {"rig_check": {"calibration_source": "bag", "tolerance": {"height_m": 0.03,
                                                                   "angle_deg": 2.0},
                         "cameras": {"posture_camera": {"status": "no floor"},
                                     "gait_camera": {"status": "ok"}}}}
    floor = {"input": {"floor_calibration": {
        "cameras": {"gait_camera": {"height_m": 0.402, "pitch_deg": -44.0, "roll_deg": 0.4,
                                    "frames_used": 28, "frames_tried": 30}},
        "documented_mounting": ["posture_camera"]}}}
    trained = ("131 sessions (simulated), 13760 frame sets at 10 Hz, 131 subjects (steps "
               "2800-5200; the first 2800 on 101 of them)")
    with use_language("pt"):
        assert filter_text(lowpass) == (
            "passa-baixo Butterworth de fase nula, ordem 4, corte 6 Hz; falhas até 0,25 s "
            "preenchidas")
        assert filter_text({"name": "none"}) == "nenhum"
        assert calibration_text(rig) == (
            "da gravação; verificada contra o chão que cada câmara vê (tolerância 3 cm / 2°): "
            "postura (superior) sem chão à vista, marcha (inferior) concorda")
        assert calibration_text(floor).startswith("sem calibração na gravação; marcha (inferior):"
                                                  " altura 0,402 m, inclinação -44,0°")
        assert training_data_text(trained) == (
            "131 sessões (simuladas), 13760 conjuntos de imagens a 10 Hz, 131 sujeitos (passos de "
            "treino 2800–5200; os primeiros 2800 em 101 delas)")
    with use_language("es"):
        assert filter_text({"name": "one_euro", "min_cutoff_hz": 1.0, "beta": 0.007,
                            "d_cutoff_hz": 1.0}).startswith("One-Euro (Casiez")
        assert training_data_text("a trainer's own words") == "a trainer's own words"
    assert filter_text({"name": "other", "x": 1}) == "name = other, x = 1"  # as recorded
    for odd in ({"input": {"floor_calibration": {"cameras": {"gait_camera": {"height_m": "x"}}}}},
                {"input": {"floor_calibration": {"cameras": [1, 2]}}},
                {"rig_check": {"tolerance": "3 cm", "cameras": {}}},
                {"rig_check": {"cameras": {"gait_camera": "ok"}}}):
        assert calibration_text(odd) == "not available"  # a hand-edited record: no traceback



def test_the_toe_despike_is_stated_beside_the_filter_in_the_reports_language(
    tmp_path: Path,
) -> None:
    import json

    from gaitlab.report.i18n import use_language
    from gaitlab.report.recorded import despike_text
    from gaitlab.report.render import build_context
    from gaitlab.report.session import load_session

    despike = {"method": "Hampel identifier on each toe's offset from its ankle, before the "
                         "low-pass", "half_window_s": 0.1, "k_mad": 3.0, "floor_m": 0.02,
               "replaced_fraction": {"l_toe": 0.005, "r_toe": 0.0734}}
    assert despike_text(despike) == (
        "toe spikes replaced before it (Hampel identifier on each toe's offset from its ankle, "
        "± 0.1 s, 3 scaled MADs, at least 2 cm): 0.5 % of the left toe's frames, 7.3 % of the "
        "right's")
    with use_language("pt"):
        assert "7,3 % do direito" in despike_text(despike)
    assert despike_text({"half_window_s": 0.1}) == "half_window_s = 0.1"  # as recorded
    folder = write_session(tmp_path / "s", n_cycles=4, seed=1)
    run = json.loads((folder / "run.json").read_text())
    run["filter"] = {"name": "butterworth_zero_phase", "cutoff_hz": 6.0, "order": 4,
                     "max_gap_s": 0.2}
    run["toe_despike"] = despike
    (folder / "run.json").write_text(json.dumps(run))
    shown = build_context(load_session(folder))["method"]["filter"]
    assert shown.startswith("zero-phase Butterworth") and "; toe spikes replaced" in shown
    # no despike ran (the One-Euro filter, --filter none, an older run.json): nothing said
    del run["toe_despike"]
    (folder / "run.json").write_text(json.dumps(run))
    assert "toe" not in build_context(load_session(folder))["method"]["filter"]
