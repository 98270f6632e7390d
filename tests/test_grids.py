"""The run's grid figures as the core draws them (lwrsim.viz.grids, lwrsim-plot):
the traces' colours where the data put them, read from the PNG's pixels inside
each panel's box, as tests/test_plots.py reads matplotlib's drawing of the same
description."""

import numpy as np
import pytest
from figure_pixels import blend_mask, colour_mask, image, trace_slope

import lwrsim
from lwrsim.viz import grids

NAMES = ["A1", "A2"]
DPI = 100


def _draw(tmp_path, g, name="fig.png"):
    path = tmp_path / name
    (boxes,) = grids.write_pngs([(path, g)], DPI)
    return image(str(path)), [(slice(y0 + 2, y1 - 2), slice(x0 + 2, x1 - 2)) for x0, y0, x1, y1 in boxes]


def _tracking(sign: float):
    t = np.linspace(0.0, 1.0, 500)
    ref = np.zeros((len(t), 2))
    meas = np.zeros((len(t), 2))
    meas[:, 1] = sign * 0.01 * t
    return grids.tracking_grid(t, ref, meas, np.array([True, True]), NAMES, "position", 0)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_the_core_draws_the_measurement_and_the_error_where_they_go(tmp_path, sign):
    img, boxes = _draw(tmp_path, _tracking(sign))
    assert img.shape[:2] == (int(round((1.55 * 2 + 1.0) * DPI)), 11 * DPI)
    left, right = boxes[2], boxes[3]  # joint 2 (no legend): the ramp, and its error
    meas = blend_mask(img, grids.MEAS_STYLE["color"])
    err = blend_mask(img, grids.ERR_STYLE["color"])
    for mask in (meas[left], err[right]):
        assert mask.sum() > 100 and np.unique(np.nonzero(mask)[1]).size > 0.3 * mask.shape[1]
    assert trace_slope(meas[left]) == pytest.approx(sign, abs=0.02)
    assert trace_slope(err[right]) == pytest.approx(-sign, abs=0.02)
    assert meas[right].sum() == 0 and err[left].sum() == 0  # each colour in its own column
    other, _ = _draw(tmp_path, _tracking(-sign), "other.png")
    assert (np.abs(other - img).max(axis=-1) > 0.5)[left].sum() > 100


def test_the_core_marks_the_clipped_samples_in_red_and_draws_the_limits(tmp_path):
    t = np.linspace(0.0, 1.0, 400)
    tau = np.outer(np.sin(2 * np.pi * t), [50.0, 10.0])
    clipped = np.zeros_like(tau, dtype=bool)
    clipped[180:220, 0] = True
    img, (first, second) = _draw(tmp_path, grids.torque_grid(t, tau, tau, np.array([60.0, 60.0]), clipped, NAMES))
    red = colour_mask(img, grids.PURE_RED)
    assert red[first].sum() > 20 and red[second].sum() == 0
    cols = np.nonzero(red[first])[1] / red[first].shape[1]
    assert np.mean((0.4 < cols) & (cols < 0.6)) > 0.9  # (the rest: the legend's marker)
    # ±τ_max: the limit's grey rows near the top and the bottom of the second panel
    # (its data, ±10, sit in the middle sixth of ±60 plus the margins).
    grey = blend_mask(img, "#737373")[second]
    rows = np.nonzero(grey.sum(axis=1) > 0.2 * grey.shape[1])[0] / grey.shape[0]
    assert rows.size and rows.min() < 0.1 and rows.max() > 0.9


def test_the_warnings_are_written_in_red_at_the_bottom(tmp_path):
    g = _tracking(1.0)
    g["footer"] = grids.warning_lines(["joint A1 clipped at 100 samples"])
    img, boxes = _draw(tmp_path, g)
    red = blend_mask(img, "#ff0000")
    bottom = max(b[0].stop for b in boxes)
    assert red[bottom + 30 :].sum() > 50  # the text, under the time axis's labels
    assert grids.warning_lines(["x" * 400])[0].startswith("WARNING: ")
    assert sum(len(s) for s in grids.warning_lines(["word " * 100])) <= 300 + 9 + 3


def test_matplotlib_and_the_core_draw_the_same_description(tmp_path):
    """A figure of Result.plot (matplotlib) and the run directory's PNG (the core)
    show the same traces: the measured ramp in the same panel, the same way."""
    from figure_pixels import axes_box

    from lwrsim.viz.plots import grid_figure

    g = _tracking(1.0)
    fig = grid_figure(g)
    mpl = colour_mask(image(fig), grids.MEAS_STYLE["color"])[axes_box(fig, fig.axes[2])]
    img, boxes = _draw(tmp_path, g)
    core = blend_mask(img, grids.MEAS_STYLE["color"])[boxes[2]]
    assert trace_slope(mpl) == pytest.approx(trace_slope(core), abs=0.02) and trace_slope(core) > 0.98


def test_a_run_directory_has_the_cores_figures_at_the_scenarios_dpi(tmp_path):
    r = lwrsim.run("joint", plant="analytic", out=tmp_path / "run", timing__duration=0.3, output__dpi=50)
    for stem in ("positions", "velocities", "accelerations", "torques"):
        img = image(str(tmp_path / "run" / f"{stem}.png"))
        n = r.robot.dof
        assert img.shape[:2] == (int(round((1.55 * n + 1.0) * 50)), 550), stem
        assert blend_mask(img, grids.BLUE).sum() > 500, stem  # the measured (or commanded) traces
    assert not list((tmp_path / "run").glob(".*.png.*"))  # no temporary file left


def test_a_bad_description_is_refused_by_name(tmp_path):
    g = _tracking(1.0)
    g["panels"] = g["panels"][:3]
    with pytest.raises(ValueError, match="3 panels for a grid of 2 x 2"):
        grids.write_pngs([(tmp_path / "bad.png", g)], DPI)
    g = _tracking(1.0)
    g["panels"][0]["lines"][0]["dash"] = "-."
    with pytest.raises(ValueError, match=r"panels\[0\]\.lines\[0\]\.dash"):
        grids.write_pngs([(tmp_path / "bad.png", g)], DPI)
