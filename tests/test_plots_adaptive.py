"""Tests of wafer_lib.figures.adaptive: each figure draws its data (checked on the Axes)."""

import numpy as np
from matplotlib.figure import Figure
from numpy.testing import assert_allclose

from wafer_lib.figures import adaptive as plots_adaptive
from wafer_lib.models.data import Trial


def _trial(scale=1.0):
    t = np.arange(10) * 4e-4
    e = scale * np.linspace(-1e-6, 1e-6, 10)
    phase = np.array(["rest"] * 3 + ["acceleration"] * 3 + ["scan"] * 4)
    z = np.zeros(10)
    return Trial(t, z, -e, e, z, z, phase, 4e-4)


def test_estimates_figure_draws_estimates_and_ideal_lines():
    t = np.arange(5.0)
    theta = np.arange(15.0).reshape(5, 3)
    fig = plots_adaptive.estimates_figure(t, theta, [0.5, -0.3, -0.15], ("xi", "A_1", "B_1"))
    assert isinstance(fig, Figure)
    lines = fig.axes[0].get_lines()
    assert len(lines) == 6  # one estimate and one ideal line per parameter
    assert_allclose(lines[2].get_ydata(), theta[:, 1])
    assert_allclose(lines[3].get_ydata(), [-0.3, -0.3])


def test_error_figure_scan_panel_holds_only_scan_samples():
    fig = plots_adaptive.error_figure({"a": _trial(), "b": _trial(2.0)})
    a_all, a_scan = fig.axes
    assert len(a_all.get_lines()) == 2
    assert_allclose(a_scan.get_lines()[1].get_ydata(), 2.0 * np.linspace(-1, 1, 10)[6:])


def test_sign_figure_and_rho_sweep_figure():
    fig = plots_adaptive.sign_figure(
        {"+1": _trial(), "-1": _trial(3.0)}, {"+1": np.ones((10, 2)), "-1": np.zeros((10, 2))}
    )
    assert len(fig.axes[0].get_lines()) == 2 and len(fig.axes[1].get_lines()) == 4
    fig = plots_adaptive.rho_sweep_figure(
        [1e-6, 1e-5],
        [2e-7, 3e-7],
        [1e-2, 1e-7],
        chosen=1e-5,
        baseline_rms=4e-7,
        baseline_energy=1e-7,
    )
    assert_allclose(fig.axes[1].get_lines()[0].get_ydata(), [1e-2, 1e-7])
    assert fig.axes[0].get_xscale() == "log"
