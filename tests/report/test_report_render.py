"""The physician's report: structure, numbers, self-containment, escaping, bad input."""

from __future__ import annotations

import html as htmllib
import json
import re
from html.parser import HTMLParser
from pathlib import Path

import pandas as pd
import pypdfium2
import pytest
from support.report_fixtures import write_session

from gaitlab.cli import main
from gaitlab.errors import OutputError, ReportError
from gaitlab.report import write_report
from gaitlab.report.keytable import KEY_PARAMETERS
from gaitlab.report.norms import load_norms
from gaitlab.report.render import build_context, render_html
from gaitlab.report.session import load_session

SECTIONS = ("header", "key-findings", "data-quality", "curves", "detail", "method")


def pdf_text(path: Path) -> tuple[int, str]:
    doc = pypdfium2.PdfDocument(path)
    try:
        pages = [doc[i].get_textpage().get_text_range() for i in range(len(doc))]
        return len(doc), "\n".join(pages)
    finally:
        doc.close()


class _Cells(HTMLParser):
    """Collects the key table's data-* cells and every src/href/style attribute."""

    def __init__(self) -> None:
        super().__init__()
        self.cells: list[dict[str, str]] = []
        self.param: str | None = None
        self.urls: list[str] = []
        self.tags: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = {k: v or "" for k, v in attrs}
        self.tags.append(tag)
        if tag == "tr" and "data-param" in a:
            self.param = a["data-param"]
        if tag == "td" and "data-value" in a and self.param:
            self.cells.append({"param": self.param, **a})
        for key in ("src", "href", "xlink:href", "data", "action", "poster"):
            if key in a:
                self.urls.append(a[key])


@pytest.fixture(scope="module")
def session_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_session(tmp_path_factory.mktemp("s") / "session", n_cycles=14, seed=3)


@pytest.fixture(scope="module")
def report(session_dir: Path) -> tuple[str, Path]:
    result = write_report(session_dir, norms="schwartz2008-free")
    assert result.html_path is not None and result.pdf_path is not None
    return result.html_path.read_text(encoding="utf-8"), result.pdf_path


def test_every_section_present_in_order(report: tuple[str, Path]) -> None:
    html, pdf = report
    positions = [html.find(f'<section id="{s}"') for s in SECTIONS]
    assert all(p >= 0 for p in positions), dict(zip(SECTIONS, positions, strict=True))
    assert positions == sorted(positions)
    _, text = pdf_text(pdf)
    for heading in ("1. Session", "2. Key findings", "3. Data quality",
                    "4. Kinematics over the gait cycle", "5. Spatio-temporal detail",
                    "6. Method and limits"):
        assert heading in text
    # a keypoint session's eight curve figures (no hip angle), each an inline SVG
    assert html.count('class="fig" data-variable=') == 8
    assert 'data-variable="hip_flexion_deg"' not in html
    assert "Hip flexion (+) / extension (−) not reported" in html
    assert html.count("<svg") >= 10


def test_key_table_numbers_equal_cycles_table(report: tuple[str, Path], session_dir: Path) -> None:
    html, _ = report
    cycles = pd.read_csv(session_dir / "cycles.csv")
    valid = cycles[cycles["valid"]]
    parser = _Cells()
    parser.feed(html)
    by_key = {(c["param"], c["data-side"]): c for c in parser.cells}
    assert len(by_key) == sum(2 if p.per_side else 1 for p in KEY_PARAMETERS)
    for p in KEY_PARAMETERS:
        for side in ("left", "right") if p.per_side else ("both",):
            rows = valid if side == "both" else valid[valid["side"] == side]
            expected = rows[p.column].mean()
            cell = by_key[(p.column, side)]
            assert float(cell["data-value"]) == pytest.approx(expected, rel=1e-12)
            assert int(cell["data-n"]) == len(rows)
            shown = f"{expected * p.scale:.{p.decimals}f}".replace("-", "−")
            assert f">{shown} ± " in html.replace("\n", "")


def test_html_is_self_contained(report: tuple[str, Path]) -> None:
    html, _ = report
    parser = _Cells()
    parser.feed(html)
    external = [u for u in parser.urls if not u.startswith("#")]
    assert external == []
    assert "script" not in parser.tags and "link" not in parser.tags
    assert "@import" not in html
    assert not re.search(r"url\(\s*['\"]?(?!#)", html)
    assert not re.search(r"(src|href)\s*=\s*['\"]?\s*(https?:)?//", html, re.IGNORECASE)
    # the only URLs left are the SVG and XLink namespace names, which are never fetched
    urls = set(re.findall(r"https?://[^\s\"'<>)]+", html))
    assert urls <= {"http://www.w3.org/2000/svg", "http://www.w3.org/1999/xlink"}, urls


def test_pdf_page_count_sane(report: tuple[str, Path]) -> None:
    n_pages, _ = pdf_text(report[1])
    assert 3 <= n_pages <= 8


def test_band_names_its_population(report: tuple[str, Path]) -> None:
    html, pdf = report
    assert "typically developing children" in html
    # Schwartz has hip/knee/ankle/pelvis only: the four others must say there is no band
    assert html.count("no band: the norms file has no data for this variable") == 4
    assert "Schwartz" in pdf_text(pdf)[1]


def test_units_on_every_key_row(report: tuple[str, Path]) -> None:
    html, _ = report
    for p in KEY_PARAMETERS:
        assert (f'{htmllib.escape(p.label)} <span class="unit">({htmllib.escape(p.unit)})'
                '</span>') in html


HOSTILE = "<script>alert('x')</script> O'Brien \"Zoë\" Łukasz Ζωή Юлия & co"


def test_hostile_metadata_is_text(tmp_path: Path) -> None:
    folder = write_session(
        tmp_path / "s", n_cycles=6, patient_id=HOSTILE,
        warnings=['<img src="http://evil.example/x.png" onerror="alert(1)">'],
    )
    result = write_report(folder)
    html = result.html_path.read_text(encoding="utf-8")  # type: ignore[union-attr]
    assert "<script" not in html and "<img" not in html
    assert "&lt;script&gt;" in html
    parser = _Cells()
    parser.feed(html)
    assert "script" not in parser.tags and "img" not in parser.tags
    _, text = pdf_text(result.pdf_path)  # type: ignore[arg-type]
    flat = re.sub(r"\s+", " ", text)
    assert "<script>alert('x')</script>" in flat
    for word in ("O'Brien", '"Zoë"', "Łukasz", "Ζωή", "Юлия"):
        assert word in flat


def test_no_valid_cycle_says_so(tmp_path: Path) -> None:
    folder = write_session(tmp_path / "s", n_cycles=5, all_invalid=True)
    result = write_report(folder, norms="schwartz2008-free")
    html = result.html_path.read_text(encoding="utf-8")  # type: ignore[union-attr]
    assert 'id="poor-data"' in html
    assert "No valid gait cycle" in html
    assert 'data-variable=' not in html  # no empty charts or boxes: one line says why
    assert "there are no curves to show" in html
    assert 'class="key"' not in html
    _, text = pdf_text(result.pdf_path)  # type: ignore[arg-type]
    assert "No valid gait cycle" in text
    assert any("No valid gait cycle" in n for n in result.notes)


def test_poor_data_banner_at_top(tmp_path: Path) -> None:
    folder = write_session(tmp_path / "s", n_cycles=4, invalid_every=2)
    run = json.loads((folder / "run.json").read_text())
    run["mean_conf"] = 0.3
    run["frame_sets"] = {"analysed": 100, "dropped": 60, "unmatched": 4}
    (folder / "run.json").write_text(json.dumps(run))
    html = render_html(build_context(load_session(folder)))
    banner = html.find('id="poor-data"')
    assert 0 < banner < html.find('<section id="header"')
    for fragment in ("Mean keypoint confidence is low", "of the frame sets were dropped",
                     "Only 2 valid left cycle(s)"):
        assert fragment in html


def test_good_data_has_no_banner(report: tuple[str, Path]) -> None:
    assert 'id="poor-data"' not in report[0]


def test_missing_norms_file_is_an_error_and_writes_nothing(tmp_path: Path) -> None:
    folder = write_session(tmp_path / "s", n_cycles=4)
    with pytest.raises(ReportError, match=r"norms file .*nope\.json not found"):
        write_report(folder, norms=tmp_path / "nope.json")
    assert not (folder / "report.html").exists() and not (folder / "report.pdf").exists()
    assert main(["report", str(folder), "--norms", str(tmp_path / "nope.json")]) == 2


def test_norms_for_other_variables_show_no_band(tmp_path: Path) -> None:
    folder = write_session(tmp_path / "s", n_cycles=4)
    norms = {
        "format": "gaitlab-norms", "format_version": 1,
        "population": "racehorses at trot", "source": "a test",
        "curves": {"fetlock_flexion_deg": {"pct": [0, 100], "mean": [0, 1], "sd": [1, 1]}},
        "parameters": {"hoof_area_m2": {"low": 0.0, "high": 1.0}},
    }
    path = tmp_path / "horse.json"
    path.write_text(json.dumps(norms))
    ctx = build_context(load_session(folder), norms=load_norms(path))
    assert all(c["svg"] is None or "no band" in c["note"] for c in ctx["curves"])
    assert len(ctx["missing_band"]) == 9
    assert all(r.norm is None for r in ctx["key_rows"])
    assert all("#9a9a9a" not in (c["svg"] or "") for c in ctx["curves"])  # no band drawn
    html = render_html(ctx)
    assert "racehorses at trot" in html
    assert html.count("no band: the norms file has no data for this variable") == 8
    assert "not available" in html  # normal ranges


def test_no_band_drawn_without_matching_norms(tmp_path: Path) -> None:
    # the band is the only grey (#9a9a9a) fill: present with Schwartz, absent without
    folder = write_session(tmp_path / "s", n_cycles=4)
    session = load_session(folder)
    with_band = build_context(session, norms=None)
    knee = next(c for c in with_band["curves"] if c["variable"] == "knee_flexion_deg")
    assert "#9a9a9a" not in knee["svg"]
    ctx = build_context(session, norms=load_norms("schwartz2008-free"))
    knee = next(c for c in ctx["curves"] if c["variable"] == "knee_flexion_deg")
    trunk = next(c for c in ctx["curves"] if c["variable"] == "trunk_inclination_frontal_deg")
    assert "#9a9a9a" in knee["svg"] and "#9a9a9a" not in trunk["svg"]


def test_out_of_range_values_are_flagged(tmp_path: Path) -> None:
    folder = write_session(tmp_path / "s", n_cycles=6)
    norms = {
        "format": "gaitlab-norms", "format_version": 1,
        "population": "test population", "source": "a test",
        "parameters": {
            "cadence_steps_per_min": {"low": 90.0, "high": 110.0, "source": "range A"},
            "knee_rom_deg": {"low": 60.0, "high": 70.0, "source": "range B"},
        },
    }
    path = tmp_path / "n.json"
    path.write_text(json.dumps(norms))
    result = write_report(folder, norms=path, formats=("html",))
    html = result.html_path.read_text(encoding="utf-8")  # type: ignore[union-attr]
    rows = {m.group(1): m.group(0) for m in
            re.finditer(r'<tr data-param="([a-z_]+)">.*?</tr>', html, re.DOTALL)}
    assert "outside range" in rows["knee_rom_deg"]  # fixture knee ROM ≈ 55°
    assert "outside range" not in rows["cadence_steps_per_min"]  # ≈ 100 steps/min
    assert "90.0–110.0" in rows["cadence_steps_per_min"]
    assert "range B" in html


def test_unwritable_output(tmp_path: Path) -> None:
    folder = write_session(tmp_path / "s", n_cycles=4)
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    with pytest.raises(OutputError, match="a_file"):
        write_report(folder, out_dir=blocker / "sub")
    assert main(["report", str(folder), "--out", str(blocker / "sub")]) == 2


def test_existing_report_kept_without_overwrite(tmp_path: Path) -> None:
    folder = write_session(tmp_path / "s", n_cycles=4)
    (folder / "report.html").write_text("old")
    with pytest.raises(OutputError, match="exists"):
        write_report(folder)
    assert (folder / "report.html").read_text() == "old"
    assert not (folder / "report.pdf").exists()


def test_missing_cycles_table(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    with pytest.raises(ReportError, match=r"no cycles\.csv"):
        write_report(tmp_path / "empty")


def test_optional_files_missing_show_not_available(tmp_path: Path) -> None:
    folder = write_session(tmp_path / "s", n_cycles=4, run=False, curves=False)
    html = render_html(build_context(load_session(folder)))
    assert "not available: the session has no curves.csv" in html
    assert "Frame sets analysed</td><td class=\"num\">not available" in html


def test_template_override_folder(tmp_path: Path) -> None:
    folder = write_session(tmp_path / "s", n_cycles=4)
    custom = tmp_path / "templates"
    custom.mkdir()
    (custom / "report.html.j2").write_text(
        "<html><body><h1>Lab X</h1>{{ header.patient }}</body></html>"
    )
    result = write_report(folder, templates_dir=custom, formats=("html",))
    assert result.html_path.read_text() == "<html><body><h1>Lab X</h1>PAT-0001</body></html>"  # type: ignore[union-attr]


def test_packaged_templates_exist() -> None:
    from importlib import resources

    base = resources.files("gaitlab.report") / "templates"
    assert (base / "report.html.j2").is_file() and (base / "report.css").is_file()


def test_cli_report(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    folder = write_session(tmp_path / "s", n_cycles=4)
    assert main(["report", str(folder), "--no-pdf"]) == 0
    assert "report.html" in capsys.readouterr().out
    assert (folder / "report.html").is_file() and not (folder / "report.pdf").exists()
    assert main(["report", str(folder), "--no-pdf"]) == 2  # exists, no --overwrite
    assert main(["report", str(folder), "--no-pdf", "--overwrite"]) == 0


def test_left_right_colours_consistent(report: tuple[str, Path]) -> None:
    from gaitlab.skeleton import SIDE_COLOURS

    html = report[0]
    assert SIDE_COLOURS == {"left": "#0072B2", "right": "#D55E00"}  # Okabe–Ito
    for colour in SIDE_COLOURS.values():
        assert colour in html  # CSS and every figure use the same two
    knee = re.search(r'data-variable="knee_flexion_deg">(.*?)</div>', html, re.DOTALL)
    assert knee is not None
    svg = knee.group(1)
    assert "#0072b2" in svg.lower() and "#d55e00" in svg.lower()


def test_report_numbers_have_units(report: tuple[str, Path]) -> None:
    html = report[0]
    for axis_label in ("gait cycle (%)", "angle (°)", "time in session (s)", "inclination (°)"):
        assert axis_label in html


def test_empty_cycles_table_and_no_events(tmp_path: Path) -> None:
    folder = write_session(tmp_path / "s", n_cycles=3)
    pd.read_csv(folder / "cycles.csv").iloc[0:0].to_csv(folder / "cycles.csv", index=False)
    (folder / "events.csv").unlink()
    result = write_report(folder, formats=("html",))
    html = result.html_path.read_text(encoding="utf-8")  # type: ignore[union-attr]
    assert "No gait cycle was found in this session." in html
    assert "No valid gait cycle" in html and 'id="poor-data"' in html


def test_one_side_only_and_missing_columns(tmp_path: Path) -> None:
    folder = write_session(tmp_path / "s", n_cycles=5)
    cycles = pd.read_csv(folder / "cycles.csv")
    cycles[cycles["side"] == "left"].drop(columns=["speed_m_s", "step_width_m"]).to_csv(
        folder / "cycles.csv", index=False)
    ctx = build_context(load_session(folder))
    assert any("Only 0 valid right cycle(s)" in p for p in ctx["poor"])
    rows = {r.param.column: r for r in ctx["key_rows"]}
    assert rows["speed_m_s"].values[0].display == "n/a"
    assert rows["step_length_m"].values[1].display == "n/a"  # right
    assert rows["step_length_m"].symmetry_display == "n/a"
    html = render_html(ctx)
    assert "n/a ± n/a" not in html
    speed = re.search(r'<tr data-param="speed_m_s">.*?</tr>', html, re.DOTALL)
    assert speed is not None and ">not available<br>" in speed.group(0)


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda f: (f / "run.json").write_text("{oops"), r"run\.json: not valid JSON"),
        (lambda f: pd.read_csv(f / "cycles.csv").assign(valid="maybe").to_csv(
            f / "cycles.csv", index=False), "column 'valid' must be true/false"),
        (lambda f: pd.read_csv(f / "cycles.csv").drop(columns=["start_s"]).to_csv(
            f / "cycles.csv", index=False), "lacks the columns start_s"),
        (lambda f: pd.read_csv(f / "cycles.csv").assign(side="middle").to_csv(
            f / "cycles.csv", index=False), "side must be left or right"),
        (lambda f: pd.read_csv(f / "curves.csv").assign(mean="abc").to_csv(
            f / "curves.csv", index=False), r"curves\.csv: column 'mean' must hold numbers"),
    ],
    ids=["run-json", "valid", "columns", "side", "curve-numbers"],
)
def test_malformed_session_tables(tmp_path: Path, edit, match: str) -> None:  # type: ignore[no-untyped-def]
    folder = write_session(tmp_path / "s", n_cycles=3)
    edit(folder)
    with pytest.raises(ReportError, match=match):
        write_report(folder)
    assert not (folder / "report.html").exists()


def test_walker_from_run_input(tmp_path: Path) -> None:
    folder = write_session(tmp_path / "s", n_cycles=3)
    run = json.loads((folder / "run.json").read_text())
    run["input"] = {"cameras": ["posture_camera", "gait_camera"], "missing_cameras": [],
                    "calibration_source": "bag (CameraInfo, /tf_static)"}
    (folder / "run.json").write_text(json.dumps(run))
    ctx = build_context(load_session(folder))
    assert ctx["header"]["walker"] == (
        "cameras: posture (upper), gait (lower); calibration from bag (CameraInfo, /tf_static)")


def _lab(linear_rgb: list[float]) -> tuple[float, float, float]:
    m = [[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]]
    xyz = [sum(m[i][j] * linear_rgb[j] for j in range(3)) for i in range(3)]
    white = (0.9505, 1.0, 1.089)

    def f(t: float) -> float:
        return t ** (1 / 3) if t > 0.008856 else 7.787 * t + 16 / 116

    fx, fy, fz = (f(max(c, 0.0) / w) for c, w in zip(xyz, white, strict=True))
    return 116 * fy - 16, 500 * (fx - fy), 200 * (fy - fz)


def _linear(hex_colour: str) -> list[float]:
    rgb = [int(hex_colour[i:i + 2], 16) / 255 for i in (1, 3, 5)]
    return [c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4 for c in rgb]


# Dichromat simulation in linear RGB (Viénot, Brettel & Mollon 1999)
_DICHROMATS = {
    "normal": [[1, 0, 0], [0, 1, 0], [0, 0, 1]],
    "protanopia": [[0.11238, 0.88762, 0], [0.11238, 0.88762, 0], [0.00401, -0.00401, 1]],
    "deuteranopia": [[0.29275, 0.70725, 0], [0.29275, 0.70725, 0], [-0.02234, 0.02234, 1]],
}


@pytest.mark.parametrize("vision", list(_DICHROMATS))
def test_side_colours_distinct_for_colour_blind_readers(vision: str) -> None:
    from gaitlab.skeleton import SIDE_COLOURS

    m = _DICHROMATS[vision]
    labs = []
    for side in ("left", "right"):
        lin = _linear(SIDE_COLOURS[side])
        labs.append(_lab([sum(m[i][j] * lin[j] for j in range(3)) for i in range(3)]))
    delta_e = sum((a - b) ** 2 for a, b in zip(*labs, strict=True)) ** 0.5
    assert delta_e > 40, (vision, labs)  # CIE76; ~2.3 is a just-noticeable difference


@pytest.mark.slow
def test_the_clinics_protocol_and_notes_are_shown_and_the_path_is_not(tmp_path: Path) -> None:
    # What a batch manifest carries into run.json: the clinic's own words.
    folder = write_session(tmp_path / "s", n_cycles=6)
    run = json.loads((folder / "run.json").read_text("utf-8"))
    run["session"]["protocol"] = "10 m corridor with walker"
    run["session"]["notes"] = "first visit after knee surgery\npain 3/10"
    (folder / "run.json").write_text(json.dumps(run), "utf-8")
    result = write_report(folder, overwrite=True)
    _, text = pdf_text(result.pdf_path)  # type: ignore[arg-type]
    flat = re.sub(r"\s+", " ", text)
    assert "10 m corridor with walker" in flat and "first visit after knee surgery" in flat
    assert "/data/recordings/PAT-0001" not in flat  # the file's name only
    assert "session_2026-11-30.bag" in flat
    anonymous = write_report(folder, anonymize=True, overwrite=True)
    html = anonymous.html_path.read_text(encoding="utf-8")  # type: ignore[union-attr]
    assert "knee surgery" not in html and "session_2026-11-30" not in html
