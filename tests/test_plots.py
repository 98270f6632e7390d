"""The figures show the data: the traces' colours where the data put them, read
from the pixels (tests/figure_pixels.py)."""

import numpy as np
import pytest
from figure_pixels import axes_box, colour_mask, image, trace_slope

from lwrsim.viz.grids import ERR_STYLE, MEAS_STYLE, torque_grid, tracking_grid
from lwrsim.viz.plots import grid_figure

NAMES = ["A1", "A2"]


def _tracking(sign: float):
    """Reference at rest, measurement at rest on joint 1 and a ramp up (sign +1) or
    down (-1) on joint 2 (whose axes have no legend): the error is the opposite ramp."""
    t = np.linspace(0.0, 1.0, 500)
    ref = np.zeros((len(t), 2))
    meas = np.zeros((len(t), 2))
    meas[:, 1] = sign * 0.01 * t
    return grid_figure(tracking_grid(t, ref, meas, np.array([True, True]), NAMES, "position", 0))


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_tracking_figure_draws_the_measurement_and_the_error_where_they_go(sign):
    fig = _tracking(sign)
    img = image(fig)
    axes = np.array(fig.axes).reshape(2, 2)
    meas = colour_mask(img, MEAS_STYLE["color"])
    err = colour_mask(img, ERR_STYLE["color"])
    left, right = axes_box(fig, axes[1][0]), axes_box(fig, axes[1][1])
    # Joint 2: the measured ramp on the left, the error ramp on the right, each a line
    # across its axes going the data's way.
    for mask in (meas[left], err[right]):
        assert mask.sum() > 100 and np.unique(np.nonzero(mask)[1]).size > 0.3 * mask.shape[1]
    assert trace_slope(meas[left]) == pytest.approx(sign, abs=0.02)
    assert trace_slope(err[right]) == pytest.approx(-sign, abs=0.02)
    # Each colour stays in its own column.
    assert meas[right].sum() == 0 and err[left].sum() == 0
    # The figure is drawn from the data: the other ramp gives other pixels.
    other = image(_tracking(-sign))
    assert (np.abs(other - img).max(axis=-1) > 0.5)[left].sum() > 100


def test_torque_figure_marks_the_clipped_samples_in_red():
    t = np.linspace(0.0, 1.0, 400)
    tau = np.outer(np.sin(2 * np.pi * t), [50.0, 10.0])
    clipped = np.zeros_like(tau, dtype=bool)
    clipped[180:220, 0] = True
    fig = grid_figure(torque_grid(t, tau, tau, np.array([60.0, 60.0]), clipped, NAMES))
    img = image(fig)
    red = colour_mask(img, "r")
    first, second = (axes_box(fig, ax) for ax in fig.axes)
    assert red[first].sum() > 20 and red[second].sum() == 0
    # The red marks sit where the clipped samples are: the middle fifth of the time axis.
    cols = np.nonzero(red[first])[1] / red[first].shape[1]
    assert np.mean((0.4 < cols) & (cols < 0.6)) > 0.9  # (the rest: the legend's marker)


def test_log_tick_labels_are_matplotlibs_in_plain_text():
    """PlainLogFormatter writes what matplotlib's log formatter writes in mathtext
    (10^{-3}, 2\\times10^{-5}) as plain text with superscripts."""
    from matplotlib.ticker import LogFormatterSciNotation

    from lwrsim.viz.plots import PlainLogFormatter

    cases = {1e-3: "10⁻³", 1e2: "10²", 1.0: "10⁰", -1e-4: "−10⁻⁴"}
    major, reference = PlainLogFormatter(), LogFormatterSciNotation()
    for x, text in cases.items():
        assert major(x) == text
        assert reference(x).startswith("$")  # what it replaces: mathtext
    minor = PlainLogFormatter(labelOnlyBase=False)
    assert [minor(x) for x in (2e-5, 5e-1)] == ["2×10⁻⁵", "5×10⁻¹"]
    only_decades = PlainLogFormatter(labelOnlyBase=True)
    assert only_decades(3e-3) == LogFormatterSciNotation(labelOnlyBase=True)(3e-3) == ""  # unlabelled stays so
