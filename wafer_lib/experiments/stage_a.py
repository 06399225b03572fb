"""The stage chapter as one run: paper A's loop, its reference and two baseline trials.

The chapter ``notebooks/stage_a.ipynb`` sets up the machine on which paper A compares its
feedforward methods. Everything it computes is :func:`run`:

- the classical figures of the nominal loop ``L = P C`` (Eq 2 sampled with a zero-order hold,
  the PID of Eq 3 with a filtered derivative, sampled by Tustin's map);
- the scan reference of Fig 2 (:func:`wafer_lib.models.trajectory.scan_trajectory`);
- two trials on the nominal-equal machine (:class:`wafer_lib.machines.stage_a.StageA`, with
  force ripple, Eq 5, and noise): feedback only, and the nominal feedforward ``(m a + b v)/k``
  timed for the hold (:func:`wafer_lib.models.nominal_a.nominal_feedforward`), with paper A's
  metrics (Eqs 6-7, Table 1 rows 1-7b);
- the feedforward's timing on the same machine without ripple and noise
  (:func:`wafer_lib.machines.stage_a.quiet`): ``(m a + b v)/k`` evaluated at ``t_k`` against
  the interval average;
- the wall time of one 10,000-sample trial (machine-dependent).

The tables (:func:`loop_table`, :func:`metrics_table`), the glued prose numbers
(:func:`prose_numbers`) and the chapter's checks (:func:`checks`) are functions of the run.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import pandas as pd

from wafer_lib.evaluation.metrics import METRIC_KEYS
from wafer_lib.evaluation.paper_a import TABLE_1, TABLE_1_ROWS
from wafer_lib.experiments.protocol import trial_metrics
from wafer_lib.experiments.records import Record
from wafer_lib.experiments.settings import Settings, setting
from wafer_lib.machines.stage_a import StageA, StageAParams, quiet
from wafer_lib.models.analysis import LoopProperties, loop_properties
from wafer_lib.models.data import Trial
from wafer_lib.models.nominal_a import NominalModelA, nominal_feedforward
from wafer_lib.models.trajectory import ScanProfile, Trajectory, scan_trajectory

__all__ = [
    "StageASettings",
    "StageARun",
    "run",
    "TRIALS",
    "METRIC_FORMATS",
    "loop_table",
    "reference_text",
    "metrics_table",
    "trial_cost_text",
    "prose_numbers",
    "checks",
]

#: The two baseline trials, by the name the figures and tables show.
TRIALS = ("feedback only", "nominal feedforward")
#: Samples of the trial whose wall time the chapter measures, and how many times it is timed.
_TIMING_SAMPLES = 10_000
_TIMING_REPEATS = 20
#: Formats of :func:`metrics_table` (the digits the chapter prints).
METRIC_FORMATS = {
    "feedback only": "{:.3e}",
    "nominal feedforward": "{:.3e}",
    "paper A, ILC (quoted)": "{:.3g}",
}


@dataclass(frozen=True)
class StageASettings(Settings):
    """The stage chapter's knobs: the trials' seed and the scan velocity of the reference."""

    seed: int = setting(0, low=0, high=2**32 - 1, why="a NumPy seed")
    scan_velocity: float = setting(0.1875, low=0.05, high=0.5, why="m/s; paper A scans at 0.1875")


@dataclass(frozen=True)
class StageARun(Record):
    """Everything the stage chapter computes (SI units; see the module docstring).

    ``trials`` and ``metrics`` are keyed by :data:`TRIALS`; ``metrics`` holds paper A's
    metrics 1-7b (:data:`wafer_lib.evaluation.metrics.METRIC_KEYS`) of each trial.
    ``naive_timing_error`` / ``zoh_timing_error`` are the peak errors (m) of the feedforward
    evaluated at ``t_k`` and of its interval average on the machine without ripple and noise.
    ``trial_ms`` is the median wall time (ms) of a ``timing_samples``-sample trial.
    """

    settings: StageASettings
    model: NominalModelA
    loop: LoopProperties
    reference: Trajectory
    trials: dict[str, Trial]
    metrics: dict[str, dict[str, float]]
    naive_timing_error: float
    zoh_timing_error: float
    timing_samples: int
    trial_ms: float


def run(settings: StageASettings) -> StageARun:
    """Run the stage chapter: loop figures, reference, baseline trials, timing (module doc).

    Parameters
    ----------
    settings : StageASettings
        ``seed`` draws the trials' measurement noise and non-repeating disturbance;
        ``scan_velocity`` is v of the reference (paper A: 0.1875 m/s).

    Returns
    -------
    StageARun
    """
    if not isinstance(settings, StageASettings):
        raise TypeError(f"settings must be StageASettings, got {type(settings).__name__}")
    seed, v = settings.seed, settings.scan_velocity
    model = NominalModelA()
    machine = StageA(StageAParams(), controller=model.controller)
    loop = loop_properties(model.plant_discrete(), model.controller_discrete())
    traj = scan_trajectory(ScanProfile(scan_velocity=v))
    u_ff = nominal_feedforward(model, traj)
    trials = {TRIALS[0]: machine.run(traj, None, seed=seed),
              TRIALS[1]: machine.run(traj, u_ff, seed=seed)}  # fmt: skip
    metrics = {name: trial_metrics(tr, v, loop.bandwidth) for name, tr in trials.items()}
    # The feedforward's timing, on the same machine without ripple and noise.
    still = StageA(quiet(StageAParams(), ripple=False), controller=model.controller)
    naive_ff = (model.mass * traj.acceleration + model.damping * traj.velocity) / model.gain
    e_naive = float(np.abs(still.run(traj, naive_ff).error).max())
    e_zoh = float(np.abs(still.run(traj, u_ff).error).max())
    # The cost of one trial; the first call (compiling or loading the kernel) is not timed.
    long_traj = scan_trajectory(
        ScanProfile(scan_velocity=v, scan_duration=_TIMING_SAMPLES * 4e-4 - 0.0912)
    )
    u_long = nominal_feedforward(model, long_traj)
    machine.run(long_traj, u_long, seed=seed)
    times = []
    for i in range(_TIMING_REPEATS):
        t0 = time.perf_counter()
        machine.run(long_traj, u_long, seed=seed + i)
        times.append(time.perf_counter() - t0)
    return StageARun(
        settings=settings,
        model=model,
        loop=loop,
        reference=traj,
        trials=trials,
        metrics=metrics,
        naive_timing_error=e_naive,
        zoh_timing_error=e_zoh,
        timing_samples=long_traj.n,
        trial_ms=float(np.median(times) * 1e3),
    )


def loop_table(run: StageARun) -> pd.DataFrame:
    """The nominal loop's classical figures, one row each, values as printed (text)."""
    p = run.loop
    rows = [
        ("gain crossover (bandwidth $\\omega_B/2\\pi$)", f"{p.crossover_hz:.1f} Hz"),
        ("phase margin", f"{p.phase_margin_deg:.1f} deg"),
        ("gain margin", f"{p.gain_margin_db:.1f} dB"),
        (
            "peak sensitivity $\\max \\lvert S \\rvert$",
            f"{p.peak_sensitivity_db:.2f} dB at {p.peak_sensitivity_hz:.0f} Hz",
        ),
        ("modulus margin $1/\\max \\lvert S \\rvert$", f"{p.modulus_margin:.3f}"),
        ("derivative filter corner", f"{run.model.controller.derivative_cutoff_hz:.0f} Hz"),
        ("closed loop stable", str(p.closed_loop_stable)),
    ]
    return pd.DataFrame(rows, columns=["loop property", "value"])


def reference_text(run: StageARun) -> str:
    """The reference's velocity, peak acceleration, phase durations and length, as text."""
    traj = run.reference
    p = traj.profile
    return "\n".join(
        [
            f"scan velocity        {p.scan_velocity:.4f} m/s",
            f"peak acceleration    {p.peak_acceleration:.3f} m/s^2",
            f"durations            rest {p.rest_duration:.4f} s, acceleration "
            f"{p.acceleration_duration:.4f} s, scan {p.scan_duration:.4f} s",
            f"samples              {traj.n} at Ts = {p.Ts * 1e3:.1f} ms",
        ]
    )


def metrics_table(run: StageARun) -> pd.DataFrame:
    """Paper A's metrics 1-7b of both trials beside the paper's ILC column (Table 1, quoted).

    Shown with :data:`METRIC_FORMATS`. The paper's values were measured on the real machine
    after 9 learning cycles; rows 5-6 are scaled differently (:mod:`wafer_lib.evaluation.metrics`).
    """
    paper = TABLE_1["ilc"].metrics()
    return pd.DataFrame(
        {
            "metric": [f"`{key}`" for key in METRIC_KEYS],
            "unit": [TABLE_1_ROWS[key].unit for key in METRIC_KEYS],
            **{name: [run.metrics[name][key] for key in METRIC_KEYS] for name in TRIALS},
            "paper A, ILC (quoted)": [paper[key] for key in METRIC_KEYS],
        }
    )


def trial_cost_text(run: StageARun) -> str:
    """The measured cost of one trial, e.g. ``10000 samples: median 0.85 ms per trial (...)``."""
    per_sample_us = run.trial_ms * 1e3 / run.timing_samples
    return (
        f"{run.timing_samples} samples: median {run.trial_ms:.2f} ms per trial "
        f"({per_sample_us:.3f} us per sample)"
    )


def prose_numbers(run: StageARun) -> dict[str, str]:
    """The chapter's glued numbers, formatted as the text prints them.

    ``crossover_hz``, ``phase_margin``, ``peak_s_db`` (the loop; book/intro.md quotes the first
    two), ``a_naive_timing_um`` and ``a_zoh_timing_nm`` (the feedforward's timing).
    """
    return {
        "crossover_hz": f"{run.loop.crossover_hz:.1f}",
        "phase_margin": f"{run.loop.phase_margin_deg:.1f}",
        "peak_s_db": f"{run.loop.peak_sensitivity_db:.2f}",
        "a_naive_timing_um": f"{run.naive_timing_error * 1e6:.2f}",
        "a_zoh_timing_nm": f"{run.zoh_timing_error * 1e9:.1f}",
    }


def checks(run: StageARun) -> dict[str, bool]:
    """What the chapter states of its run, ``{statement: holds}``.

    The loop is stable; the interval-average timing beats ``(m a + b v)/k`` at ``t_k`` over
    twentyfold; the nominal feedforward cuts the acceleration error tenfold; its peak matches
    Table 1's 2.44 V (row 7b) at the paper's velocity (not asked at other velocities); and the
    ripple stands out of the measurement noise during the scan.
    """
    fb, ff = (run.metrics[name] for name in TRIALS)
    paper_velocity = abs(run.settings.scan_velocity - 0.1875) < 1e-12
    conditions = {
        "the nominal closed loop is stable": run.loop.closed_loop_stable,
        "the feedforward timed at t_k leaves over 20x the error of the interval average": (
            run.naive_timing_error > 20 * run.zoh_timing_error
        ),
        "feedforward cuts the peak acceleration error at least tenfold": (
            ff["peak_error_acceleration"] < 0.1 * fb["peak_error_acceleration"]
        ),
        "peak feedforward effort within 0.05 V of the paper's 2.44 V (at v = 0.1875 m/s)": (
            abs(ff["peak_effort_ff"] - 2.44) < 0.05 if paper_velocity else True
        ),
        "ripple visible: scan RMS error over 20x the measurement noise": (
            ff["rms_error_scan"] > 20 * StageAParams().noise_std
        ),
    }
    return {text: bool(ok) for text, ok in conditions.items()}
