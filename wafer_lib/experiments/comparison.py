"""Paper A's comparison as data: Table 1 beside the paper's values, and the claims table.

The three method notebooks (ILC, iterative feedforward tuning, adaptive feedforward) each
write ``metrics.json`` with paper A's Table 1 keys at the top level (after the paper's 9 ILC
cycles, 10 IFT cycles, one adaptive run) and under ``"converged"``. This module reads those
runs, lays Table 1 out beside the quoted values of :mod:`wafer_lib.evaluation.paper_a`, and checks
each of the paper's rank claims on the computed values.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from wafer_lib import _checks
from wafer_lib.evaluation.metrics import METRIC_KEYS
from wafer_lib.evaluation.paper_a import CLAIMS, TABLE_1, TABLE_1_ROWS, Claim, claim_holds
from wafer_lib.experiments import ilc as ie
from wafer_lib.experiments.protocol import mean_metrics, nominal_bandwidth
from wafer_lib.machines.stage_a import StageA, StageAParams
from wafer_lib.methods import adaptive, fftune
from wafer_lib.models.data import Trial
from wafer_lib.models.nominal_a import NominalModelA, nominal_feedforward
from wafer_lib.models.trajectory import Trajectory
from wafer_lib.notebook.results import read_metrics

__all__ = [
    "METHOD_RUNS",
    "ClaimResult",
    "load_runs",
    "method_values",
    "table_1_markdown",
    "rank_claims",
    "claims_markdown",
    "LearnedFeedforward",
    "learned_from_run",
    "learn",
    "method_trial",
    "evaluate_learned",
    "scaled_model_error",
]

#: The notebook (and results folder) of each paper A method, keyed like paper_values.TABLE_1.
METHOD_RUNS: Mapping[str, str] = {
    "ilc": "ilc",
    "ift": "ift_feedforward",
    "adaptive": "adaptive_feedforward",
}

#: Which ``metrics.json`` section holds the numbers of each comparison.
STAGES: tuple[str, ...] = ("paper", "converged")


@dataclass(frozen=True)
class ClaimResult:
    """One row of the claims table."""

    id: str  # the claim's stable id (paper_values.CLAIMS)
    statement: str  # the claim as paper A makes it
    reproduced: bool  # whether it holds in this reproduction
    evidence: str  # the computed numbers (or study) it was judged on


def load_runs(results_dir: str | Path) -> dict[str, dict]:
    """Read the three methods' ``metrics.json`` from ``results_dir/<notebook>/``.

    Raises
    ------
    FileNotFoundError
        Naming the missing run, so the comparison cannot silently drop a method.
    """
    runs = {}
    for method, name in METHOD_RUNS.items():
        path = Path(results_dir) / name
        if not (path / "metrics.json").exists():
            raise FileNotFoundError(f"no metrics.json for {method!r} in {path}: run {name} first")
        runs[method] = read_metrics(path)
    return runs


def method_values(runs: Mapping[str, Mapping], stage: str = "paper") -> dict[str, dict]:
    """Return ``{method: {key: value}}`` of Table 1 keys for one stage of the comparison.

    ``stage="paper"`` takes the top-level numbers (the paper's iteration counts),
    ``"converged"`` the ``"converged"`` section. ``operations`` is taken per iteration
    (per run for the adaptive method), the basis of paper A's row 8 comparison.
    """
    _checks.one_of("stage", stage, STAGES)
    out = {}
    for method, m in runs.items():
        section = m if stage == "paper" else m["converged"]
        vals = {k: float(section[k]) for k in METRIC_KEYS}
        for k in METRIC_KEYS:
            vals[f"{k}_std"] = float(section.get(f"{k}_std", 0.0))
        vals["operations"] = float(_operations_per_iteration(m))
        out[method] = vals
    return out


#: The minus sign of Table 1's cells (U+2212): a line never breaks inside "1.83e−07".
_MINUS = "\u2212"


def table_1_markdown(values: Mapping[str, Mapping[str, float]]) -> str:
    """Return Table 1 as a Markdown table: computed mean +- std, the paper's value beside it.

    One column per method; each cell holds the computed value (mean ``±`` standard deviation
    over the evaluation seeds) and, after it, the paper's value labelled ``paper:``, so the
    table keeps six columns and fits a page. Minus signs are U+2212, so that a browser never
    breaks a number such as ``1.83e−07`` at its exponent (it may break after a hyphen).

    Examples
    --------
    >>> v = {m: {k: 1.0 for k in (*METRIC_KEYS, "operations")} for m in METHOD_RUNS}
    >>> table_1_markdown(v).splitlines()[0]
    '| row | metric | unit | ILC | IFT | Adaptive |'
    >>> table_1_markdown(v).splitlines()[2]
    '| 1 | Peak error during scan phase | m | 1.000e+00 ± 0.0e+00 (paper: 1.83e−07) | 1.000e+00 ± 0.0e+00 (paper: 5.25e−07) | 1.000e+00 ± 0.0e+00 (paper: 2.18e−07) |'
    """  # noqa: E501
    methods = list(METHOD_RUNS)
    head = "| row | metric | unit | " + " | ".join(TABLE_1[m].method for m in methods) + " |"
    lines = [head, "|" + "---|" * (3 + len(methods))]
    for key in (*METRIC_KEYS, "operations"):
        row = TABLE_1_ROWS[key]
        cells = []
        for m in methods:
            v = values[m][key]
            s = values[m].get(f"{key}_std", 0.0)
            ours = f"{v:.3g}" if key == "operations" else f"{v:.3e} ± {s:.1e}"
            paper = (
                TABLE_1[m].operations if key == "operations" else f"{getattr(TABLE_1[m], key):.3g}"
            )
            cells.append(f"{ours} (paper: {paper})".replace("-", _MINUS))
        lines.append(f"| {row.row} | {row.label} | {row.unit} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def rank_claims(values: Mapping[str, Mapping[str, float]]) -> list[ClaimResult]:
    """Check every rank claim of paper A (``direction`` set) on computed ``values``.

    A claim holds when its method is strictly lower (higher) than each rival on each of its
    rows, as :func:`wafer_lib.evaluation.paper_a.claim_holds` defines; the evidence lists the
    numbers compared.
    """
    out = []
    for claim in CLAIMS:
        if claim.direction is None:
            continue
        ok = claim_holds(claim, values)
        out.append(ClaimResult(claim.id, claim.statement, ok, _evidence(claim, values)))
    return out


def claims_markdown(results: list[ClaimResult]) -> str:
    """Return the claims table as Markdown: claim, reproduced or not, evidence."""
    lines = ["| claim | reproduced | evidence |", "|---|---|---|"]
    for r in results:
        lines.append(f"| {r.statement} | {'yes' if r.reproduced else '**no**'} | {r.evidence} |")
    return "\n".join(lines)


@dataclass(frozen=True)
class LearnedFeedforward:
    """What a method learned, in a form that can be applied to any reference."""

    method: str  # "ilc", "ift" or "adaptive"
    reference: Trajectory  # the reference it learned on
    u_ff: NDArray[np.float64] | None = None  # ILC: the learned signal (trajectory specific)
    theta: NDArray[np.float64] | None = None  # IFT: tuned parameters of Eqs (18)-(19)
    structure: fftune.FeedforwardStructure | None = None  # IFT: the tuned structure
    params: adaptive.AdaptiveParams | None = None  # adaptive: the online law (runs again)
    iterations: int = 0  # learning iterations spent (trials for ILC/IFT updates)


def learned_from_run(method: str, run_dir: str | Path, reference: Trajectory) -> LearnedFeedforward:
    """Rebuild what a method notebook learned from its saved results (the paper's stage).

    ILC: ``u_ff`` of ``signals.npz`` (after 9 cycles); IFT: ``theta`` of ``signals.npz`` and
    ``structure`` of ``metrics.json`` (after 10 iterations); adaptive: ``params`` of
    ``metrics.json`` (the law restarts from zero estimates, as in one run).
    """
    _checks.one_of("method", method, tuple(METHOD_RUNS))
    run_dir = Path(run_dir)
    metrics = read_metrics(run_dir)
    with np.load(run_dir / "signals.npz") as z:
        if method == "ilc":
            u = np.asarray(z["u_ff"], dtype=float)
            _checks.same_length(u_ff=u, reference=reference.position)
            return LearnedFeedforward(method, reference, u_ff=u, iterations=9)
        if method == "ift":
            structure = fftune.FeedforwardStructure(**metrics["structure"])
            return LearnedFeedforward(
                method,
                reference,
                theta=np.asarray(z["theta"], dtype=float),
                structure=structure,
                iterations=int(metrics["iterations"]),
            )
    return LearnedFeedforward(method, reference, params=_adaptive_params(metrics))


def learn(
    method: str,
    machine: StageA,
    reference: Trajectory,
    *,
    run: Mapping | None = None,
    model: NominalModelA | None = None,
    seed: int = 0,
    iterations: int | None = None,
) -> LearnedFeedforward:
    """Learn one method's feedforward on ``machine`` with the settings of its chapter's run.

    Parameters
    ----------
    method : {"ilc", "ift", "adaptive"}
        The method.
    machine, reference : StageA, Trajectory
        Where and what it learns.
    run : mapping, optional
        The method run's ``metrics.json`` (see :func:`load_runs`): its settings are reused,
        so a study repeats what the chapter did. Without it, the chapters' defaults: ILC
        norm-optimal with a 500 Hz Q-filter on the learned correction, 9 cycles; IFT Eqs
        (18)-(19) with two harmonics, data-driven Gauss-Newton, 10 iterations; the adaptive
        law of Eqs (22)-(26) with its defaults (nothing is learned before its run).
    model : NominalModelA, optional
        What the method knows; Eq (2) by default.
    seed : int
        Seed of the learning trials.
    iterations : int, optional
        Overrides the run's (or default) number of learning iterations.
    """
    _checks.one_of("method", method, tuple(METHOD_RUNS))
    model = NominalModelA() if model is None else model
    run = {} if run is None else run
    if iterations is not None:
        iterations = _checks.positive_int("iterations", iterations)
    if method == "ilc":
        k = iterations or int(run.get("iterations", 9))
        law = ie.ilc_law(
            "norm_optimal",
            model,
            reference.n,
            weight_du=float(run.get("weight_du", 1e-11)),
            q_cutoff_hz=float(run.get("q_cutoff_hz", 500.0)),
        )
        base = nominal_feedforward(model, reference)
        res = ie.run_ilc_experiment(machine, reference, law, k, base=base, seed=seed)
        return LearnedFeedforward(method, reference, u_ff=np.asarray(res.u_ff[-1]), iterations=k)
    if method == "ift":
        k = iterations or int(run.get("iterations", 10))
        structure = fftune.FeedforwardStructure(**run.get("structure", {}))
        settings = dataclasses.replace(
            fftune.TuningSettings(**run.get("settings", {})), iterations=k
        )
        res = fftune.tune_feedforward(machine, reference, structure, settings, model, seed=seed)
        return LearnedFeedforward(
            method, reference, theta=np.asarray(res.theta[-1]), structure=structure, iterations=k
        )
    return LearnedFeedforward(method, reference, params=_adaptive_params(run))


def _adaptive_params(run: Mapping) -> adaptive.AdaptiveParams:
    if "params" not in run:
        return adaptive.AdaptiveParams()
    p = dict(run["params"])
    for key in ("theta_min", "theta_max"):
        if isinstance(p.get(key), list):
            p[key] = tuple(p[key])
    return adaptive.AdaptiveParams(**p)


def method_trial(
    learned: LearnedFeedforward,
    machine: StageA,
    reference: Trajectory,
    *,
    model: NominalModelA | None = None,
    seed: int = 0,
) -> Trial:
    """Run the learned feedforward on ``reference`` (the learned one or a new one) once.

    ILC reuses its signal (only valid for its own trajectory); IFT evaluates its tuned
    F(s) and ripple compensator on the new reference; the adaptive law simply runs again.
    """
    model = NominalModelA() if model is None else model
    if learned.method == "ilc":
        u = ie.feedforward_for_reference(learned.u_ff, learned.reference, reference)
        return machine.run(reference, u, seed=seed)
    if learned.method == "ift":
        u = fftune.feedforward_signal(reference, learned.theta, learned.structure, model)
        return machine.run(reference, u, seed=seed)
    return adaptive.run_adaptive(machine, reference, learned.params, model=model, seed=seed).trials[
        0
    ]


def evaluate_learned(
    learned: LearnedFeedforward,
    machine: StageA,
    reference: Trajectory,
    seeds: Sequence[int],
    *,
    model: NominalModelA | None = None,
) -> dict[str, float]:
    """Mean metrics of ``learned`` on ``reference`` over ``seeds`` (evaluation protocol)."""
    model = NominalModelA() if model is None else model
    trials = [method_trial(learned, machine, reference, model=model, seed=s) for s in seeds]
    return mean_metrics(trials, reference.profile.scan_velocity, nominal_bandwidth(model))


def scaled_model_error(base: StageAParams, scale: float, nominal: NominalModelA) -> StageAParams:
    """Return ``base`` with its mass/damping/gain deviation from ``nominal`` scaled by ``scale``.

    ``scale = 0`` gives the nominal rigid body (the unmodelled resonance and delay of
    ``base`` are kept), 1 gives ``base``, 2 doubles every parameter error.

    Examples
    --------
    >>> from wafer_lib.machines.stage_a import comparison_machine
    >>> p = scaled_model_error(comparison_machine(), 2.0, NominalModelA())
    >>> round(p.mass, 2), round(p.gain, 2)
    (5.9, 10.7)
    """
    _checks.nonnegative("scale", scale)

    def mix(true, nom):
        return nom + scale * (true - nom)

    mass, damping, gain = (
        mix(base.mass, nominal.mass),
        mix(base.damping, nominal.damping),
        mix(base.gain, nominal.gain),
    )
    if not (mass > 0 and damping >= 0 and gain > 0):
        raise ValueError(
            f"scale must keep mass and gain > 0 and damping >= 0, got {scale!r} "
            f"(mass {mass:.3g}, damping {damping:.3g}, gain {gain:.3g})"
        )
    return dataclasses.replace(base, mass=mass, damping=damping, gain=gain)


def _evidence(claim: Claim, values: Mapping[str, Mapping[str, float]]) -> str:
    parts = []
    for row in claim.rows:
        nums = ", ".join(
            f"{TABLE_1[m].method} {values[m][row]:.3g}" for m in (claim.method, *claim.versus)
        )
        parts.append(f"{TABLE_1_ROWS[row].row} ({row}): {nums}")
    return "; ".join(parts)


def _operations_per_iteration(m: Mapping) -> float:
    for key in ("operations_per_iteration", "operations"):
        if key in m:
            return float(m[key])
    raise KeyError("a run's metrics.json must hold 'operations_per_iteration' or 'operations'")
