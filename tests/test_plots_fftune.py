"""Tests of wafer_lib.figures.fftune: every figure draws the data it claims to show."""

import io

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import pytest
from numpy.testing import assert_allclose

from wafer_lib.figures import fftune as plots_fftune
from wafer_lib.machines.stage_a import StageA, StageAParams
from wafer_lib.methods import fftune
from wafer_lib.models.trajectory import ScanProfile, scan_trajectory

matplotlib.use("Agg")


@pytest.fixture(autouse=True)
def _no_pyplot_figures():
    # The figures are built as matplotlib.figure.Figure, never through pyplot: a pyplot
    # figure would be shown a second time at the end of a notebook cell.
    plt.close("all")
    yield
    opened = plt.get_fignums()
    plt.close("all")
    assert opened == [], f"pyplot figures opened: {opened}"


@pytest.fixture(scope="module")
def run():
    machine = StageA(StageAParams(noise_std=0.0, disturbance_std=0.0))
    traj = scan_trajectory(ScanProfile(scan_duration=0.1))
    res = fftune.tune_feedforward(machine, traj, settings=fftune.TuningSettings(iterations=2))
    return machine, traj, res


def _render(fig):
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=40)
    assert buf.tell() > 1000  # a non-empty PNG


def test_parameter_convergence_figure_plots_each_parameter(run):
    _, _, res = run
    fig = plots_fftune.parameter_convergence_figure(res, {"theta1": 0.5}, mark=1)
    visible = [ax for ax in fig.axes if ax.get_visible()]
    assert len(visible) == len(res.names)
    for i, ax in enumerate(visible):
        assert_allclose(ax.lines[0].get_ydata(), res.theta[:, i])
    assert_allclose(visible[0].lines[1].get_ydata(), [0.5, 0.5])  # the reference line
    _render(fig)


def test_cost_figure_plots_the_cost_per_iteration(run):
    _, _, res = run
    fig = plots_fftune.cost_figure({"a": res}, mark=None)
    assert_allclose(fig.axes[0].lines[0].get_ydata(), res.cost)
    _render(fig)


def test_error_before_after_figure_plots_both_trials(run):
    machine, traj, res = run
    trials = {
        "before": machine.run(traj, fftune.feedforward_signal(traj, res.theta[0])),
        "after": machine.run(traj, fftune.feedforward_signal(traj, res.theta[-1])),
    }
    fig = plots_fftune.error_before_after_figure(trials)
    top, zoom = fig.axes
    assert_allclose(top.lines[1].get_ydata(), trials["after"].error * 1e6)
    assert zoom.lines[0].get_xdata().size == int(np.sum(traj.phase == "scan"))
    _render(fig)


def test_gradient_check_figure_shows_scaled_gradients(run):
    machine, traj, res = run
    chk = fftune.gradient_check(machine, traj, res.theta[0])
    fig = plots_fftune.gradient_check_figure({"experiment": chk})
    bars = fig.axes[0].containers
    assert_allclose([b.get_height() for b in bars[0]], chk.finite_difference * chk.steps)
    assert_allclose([b.get_height() for b in bars[1]], chk.estimated * chk.steps)
    _render(fig)


def test_regularization_figure_plots_the_collinear_pair(run):
    _, _, res = run
    fig = plots_fftune.regularization_figure({"ridge": res}, kc=0.5)
    assert_allclose(fig.axes[2].lines[0].get_ydata(), res.theta[:, 1] + 0.5 * res.theta[:, 6])
    _render(fig)


def test_readings_figure_plots_compensators_and_errors(run):
    machine, traj, res = run
    u = np.linspace(0.0, 1e-3, traj.n)
    trial = machine.run(traj, fftune.feedforward_signal(traj, res.theta[-1]))
    fig = plots_fftune.readings_figure(traj.t, traj.phase, {"velocity": u}, {"velocity": trial})
    assert_allclose(fig.axes[0].lines[0].get_ydata(), u * 1e3)
    assert_allclose(fig.axes[1].lines[0].get_ydata(), trial.error * 1e9)
    _render(fig)
