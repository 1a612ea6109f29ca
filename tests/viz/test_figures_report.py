"""Report figures: their pixel size, and one draw each (the layout pass is not repeated)."""

from __future__ import annotations

import io

import numpy as np
import pytest
from matplotlib.figure import Figure
from PIL import Image

from server.viz import figures_report as fr


def _trial() -> tuple[np.ndarray, dict[str, np.ndarray]]:
    t_s = np.arange(2000) * 1e-3
    cols = {"q_f_rad": np.sin(t_s), "dq_f_rad_s": np.cos(t_s), "tau_ext_nm": (t_s > 1.0) * 1.0}
    return t_s, cols


FIGURES = {
    # name: (draw it, figure size [in], dpi)
    "stored_trial": (
        lambda: fr.plot_stored_trial(*_trial(), start_rad=0.0, target_rad=0.5, tol_rad=0.05),
        (14, 9),
        80,
    ),
    "boxes": (
        lambda: fr.plot_measure_boxes({"sr_pct": {("M", "free"): [1.0, 2.0]}}, {}),
        (16, 3.2),
        90,
    ),
    "shares": (
        lambda: fr.plot_questionnaire_shares(
            {"Q1": {("M", "free"): {"good": 2}}}, {"Q1": [("good", "good"), ("poor", "poor")]}
        ),
        (4.5, 3.2),
        90,
    ),
    "mi": (
        lambda: fr.plot_mi_vs_tr(
            [
                {
                    "method": "M",
                    "condition": "free",
                    "success": True,
                    "tr_s": 1.0,
                    "mi_tauf_qr_nat": 0.1,
                    "cmi_qr_qf_given_k_nat": 0.2,
                    "cmi_qr_qf_given_d_nat": 0.3,
                }
            ]
        ),
        (10, 9),
        90,
    ),
}


@pytest.mark.parametrize("name", sorted(FIGURES))
def test_figure_is_a_png_of_its_size_drawn_once(name: str, monkeypatch) -> None:
    draw, (w_in, h_in), dpi = FIGURES[name]
    draws: list[Figure] = []
    real_draw = Figure.draw

    def counting_draw(self: Figure, renderer: object) -> None:
        draws.append(self)
        real_draw(self, renderer)

    monkeypatch.setattr(Figure, "draw", counting_draw)
    png = draw()
    img = Image.open(io.BytesIO(png))
    assert img.format == "PNG"
    assert img.size == (round(w_in * dpi), round(h_in * dpi))
    # savefig draws a figure that still has a layout engine twice (the tight layout
    # leaves a placeholder one); each report figure is laid out, then drawn once.
    assert len(draws) == 1
