"""Tests of figures.stage_a: every book figure draws, with the signals it claims to show."""

import io

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import pytest

from wafer_lib.figures import stage_a as plots
from wafer_lib.machines.stage_a import StageA
from wafer_lib.models.nominal_a import NominalModelA, nominal_feedforward
from wafer_lib.models.trajectory import ScanProfile, scan_trajectory

matplotlib.use("Agg")


@pytest.fixture(autouse=True)
def _close():
    yield
    plt.close("all")


def _render(fig):
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    assert buf.tell() > 1000


def test_reference_figure_plots_the_trajectory():
    traj = scan_trajectory(ScanProfile(scan_duration=0.1))
    fig = plots.reference_figure(traj)
    assert len(fig.axes) == 3
    line = fig.axes[1].lines[0]
    np.testing.assert_allclose(line.get_ydata(), traj.velocity)
    _render(fig)


def test_loop_figures_draw():
    model = NominalModelA()
    for fig in (plots.loop_bode_figure(model), plots.sensitivity_figure(model)):
        assert fig.axes and fig.axes[0].lines
        _render(fig)


def test_trial_figure_scales_error():
    traj = scan_trajectory(ScanProfile(scan_duration=0.1))
    model = NominalModelA()
    tr = StageA().run(traj, nominal_feedforward(model, traj))
    fig = plots.trial_figure({"ff": tr}, error_scale=1e-9)
    np.testing.assert_allclose(fig.axes[0].lines[0].get_ydata(), tr.error / 1e-9)
    assert "nm" in fig.axes[0].get_ylabel()
    _render(fig)
