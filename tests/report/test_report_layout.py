"""The PDF's layout: no page left nearly empty, figure legends inside their figures."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pypdfium2
import pytest
from support.report_fixtures import write_session

from gaitlab.report import figures, write_report

FOOTER_PT = 50.0
"""Text below this height (PDF points from the page's bottom edge) is the page footer."""


def content_bottoms(pdf: Path) -> list[float]:
    """For each page, the lowest text above the footer as a fraction of the page height."""
    doc = pypdfium2.PdfDocument(pdf)
    try:
        out = []
        for i in range(len(doc)):
            page = doc[i]
            text = page.get_textpage()
            bottoms = [text.get_rect(j)[1] for j in range(text.count_rects())]
            body = [b for b in bottoms if b > FOOTER_PT]
            out.append(min(body) / page.get_height() if body else 1.0)
        return out
    finally:
        doc.close()


@pytest.mark.parametrize("n_warnings", [2, 6])
def test_no_page_is_left_nearly_empty(tmp_path: Path, n_warnings: int) -> None:
    # A few warnings used to push one bullet onto page 2, which a forced page break before
    # the curves then left otherwise blank.
    warnings = [f"warning {i}: events near a gap at the recording's edge"
                for i in range(n_warnings)]
    folder = write_session(tmp_path / "s", n_cycles=14, seed=3, warnings=warnings)
    result = write_report(folder, formats=("pdf",))
    assert result.pdf_path is not None
    bottoms = content_bottoms(result.pdf_path)
    assert len(bottoms) >= 3
    # every page but the last is filled at least to its lower half (the largest block that
    # may not be split, a figure or 25 detail rows, is about a quarter of a page)
    assert all(b < 0.5 for b in bottoms[:-1]), [round(b, 2) for b in bottoms]


def _cycles_with_invalid(n: int = 12) -> pd.DataFrame:
    rng = np.random.default_rng(1)
    start = np.arange(n) * 1.2
    return pd.DataFrame({
        "side": ["left", "right"] * (n // 2),
        "start_s": start,
        "end_s": start + 1.2,
        "valid": [i % 4 != 3 for i in range(n)],
        "trunk_inclination_sagittal_deg": 8 + rng.normal(0, 1, n),
        "trunk_inclination_frontal_deg": rng.normal(0, 1, n),
    })


@pytest.mark.parametrize("with_signal", [True, False])
def test_trunk_legend_lies_inside_the_figure(with_signal: bool) -> None:
    cycles = _cycles_with_invalid()
    t = np.linspace(0, 15, 450)
    signal = (t, 8 + np.sin(t), np.cos(t)) if with_signal else None
    with plt.rc_context(figures._RC):  # type: ignore[arg-type]
        fig = figures.trunk_plot(cycles=cycles, signal=signal)
        assert fig is not None
        fig.canvas.draw()
        (legend,) = fig.legends
        box = legend.get_window_extent()
        labels = [t.get_text() for t in legend.get_texts()]
        fig_box = fig.bbox
        axes_box = fig.axes[0].get_window_extent()
        plt.close(fig)
    assert "invalid cycle" in labels and "cycle mean" in labels
    assert ("per frame" in labels) == with_signal
    assert fig_box.x0 <= box.x0 and box.x1 <= fig_box.x1, (box, fig_box)
    assert fig_box.y0 <= box.y0 and box.y1 <= fig_box.y1, (box, fig_box)
    assert box.y0 >= axes_box.y1 - 1  # above the plot, not over the data
