"""ILC experiments on paper A's stage: learning trials, evaluation, transfer, cost, diagnostics.

Glue between the machine (:class:`wafer_lib.machines.stage_a.StageA`, seen only through
``StageA.run``) and the learning laws of :mod:`wafer_lib.methods.ilc` (paper A, Eqs 8-17):

* :func:`ilc_law` builds a law by name from the nominal model (``"p_type"``, ``"inverse"``,
  ``"norm_optimal"``), with an optional zero-phase Q-filter (Eq 17);
* :func:`run_ilc_experiment` runs the learning loop on a machine, trial k with seed
  ``seed + k`` (the learning seeds of :mod:`wafer_lib.experiments.protocol`);
* :func:`evaluate_feedforward` runs a feedforward on the evaluation seeds and averages
  paper A's metrics; :func:`feedforward_for_reference` applies a learned feedforward to a new
  reference (it reuses the signal: ILC learns a signal, valid only for its trajectory);
* :func:`operation_count` counts the scalar additions and multiplications of a learning run
  (Table 1, row 8): per update, the one-off setup, the number of cycles;
* diagnostics: :func:`iteration_frequency_response` (the stationary :math:`Q(1 - H L)`),
  :func:`lifted_sigma_max` of any linear signal operator, :func:`filtfilt_operator` (scipy's
  ``filtfilt`` with its padding, the non-contractive alternative to the library's Q),
  :func:`band_energy_above` (energy of a signal near Nyquist) and :func:`error_norm_spread`
  (trial-to-trial scatter of the error norm, the noise level of a convergence check).

The learning loop never forms an N x N matrix: the laws apply T by filtering. Dense matrices
appear only in :func:`lifted_sigma_max` (small N).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence

import numpy as np
import scipy.signal
from numpy.typing import ArrayLike, NDArray

from wafer_lib import _checks
from wafer_lib.evaluation.metrics import band_energy
from wafer_lib.experiments.protocol import evaluation_seeds, mean_metrics, nominal_bandwidth
from wafer_lib.machines.stage_a import StageA
from wafer_lib.methods.counting import OperationCount
from wafer_lib.methods.ilc import (
    DIVERGENCE_FACTOR,
    IlcResult,
    InverseModelLaw,
    NormOptimalLaw,
    PTypeLaw,
    inverse_model_law,
    norm_optimal_law,
    p_type_law,
    q_filter,
    run_ilc,
)
from wafer_lib.methods.lifted import frequency_response, state_space_matrices
from wafer_lib.models.data import Trial
from wafer_lib.models.nominal_a import NominalModelA
from wafer_lib.models.trajectory import Trajectory

__all__ = [
    "LAW_NAMES",
    "ilc_law",
    "learning_trial",
    "run_ilc_experiment",
    "evaluation_trials",
    "evaluate_feedforward",
    "feedforward_for_reference",
    "operation_count",
    "iteration_frequency_response",
    "lifted_sigma_max",
    "filtfilt_operator",
    "band_energy_above",
    "error_norm_spread",
]

#: Names accepted by :func:`ilc_law`.
LAW_NAMES: tuple[str, ...] = ("p_type", "inverse", "norm_optimal")
#: Scalar operations of one second-order section of ``scipy.signal.sosfilt`` per sample
#: (transposed direct form II: 5 multiplications, 4 additions).
SOS_OPERATIONS = 9

LearningLaw = PTypeLaw | InverseModelLaw | NormOptimalLaw


def ilc_law(
    name: str,
    model: NominalModelA,
    n_samples: int,
    *,
    alpha: float = 3e4,
    gain: float = 1.0,
    weight_du: float = 1e-11,
    q_cutoff_hz: float | None = None,
    q_order: int = 4,
) -> LearningLaw:
    """Return a learning law of paper A's ILC section, built on the nominal model.

    Parameters
    ----------
    name : {"p_type", "inverse", "norm_optimal"}
        P-type (Eq 12), inverse-model (Eq 16, :math:`L = T_{u_f}^{-1}`) or norm-optimal
        (Eq 16 with the optimal L of :func:`wafer_lib.methods.ilc.norm_optimal_law`).
    model : NominalModelA
        The nominal model; the law uses its process sensitivity :math:`H_{u_f}` (Eq 11).
    n_samples : int
        Trial length N (used by the norm-optimal law), > n_d.
    alpha : float
        P-type gain, inside :func:`wafer_lib.methods.ilc.stable_alpha_range` (P-type only).
    gain : float
        Inverse-model gain, 0 < gain < 2 (inverse only).
    weight_du : float
        Norm-optimal weight on the input change (:math:`W_e = 1`), > 0 (norm-optimal only).
    q_cutoff_hz : float or None
        Cutoff of the zero-phase Butterworth Q-filter (Eq 17), in (0, Nyquist); None: Q = I.
    q_order : int
        Order of one Butterworth pass, >= 1.

    Returns
    -------
    PTypeLaw, InverseModelLaw or NormOptimalLaw

    Examples
    --------
    >>> law = ilc_law("p_type", NominalModelA(), 100, alpha=3e4)
    >>> law.n_d, law.alpha
    (1, 30000.0)
    """
    _checks.one_of("name", name, LAW_NAMES)
    if not isinstance(model, NominalModelA):
        raise ValueError(f"model must be a NominalModelA, got {model!r}")
    n = _checks.positive_int("n_samples", n_samples)
    huf = model.process_sensitivity()
    if q_cutoff_hz is not None:  # checked here so that the error names this parameter
        _checks.in_range("q_cutoff_hz", q_cutoff_hz, 0.0, 0.5 / model.Ts)
    q = None if q_cutoff_hz is None else q_filter(q_cutoff_hz, model.Ts, q_order)
    if name == "p_type":
        return p_type_law(huf, alpha, q=q)
    if name == "inverse":
        return inverse_model_law(huf, gain=gain, q=q)
    return norm_optimal_law(huf, n, weight_du=weight_du, q=q)


def learning_trial(
    machine: StageA, reference: Trajectory, seed: int = 0
) -> Callable[[NDArray[np.float64]], NDArray[np.float64]]:
    """Return ``run_trial(u_ff) -> e``: trial k on ``machine`` with seed ``seed + k``.

    Parameters
    ----------
    machine : StageA
        The machine (only its ``run`` is used).
    reference : Trajectory
        The repeated reference r of every trial.
    seed : int
        Seed of the first learning trial, >= 0; trial k uses ``seed + k`` (learning seeds of
        :mod:`wafer_lib.experiments.protocol`, disjoint from its evaluation seeds).

    Returns
    -------
    callable
        Each call runs one experiment and returns the measured error e = r - y, shape (N,).

    Examples
    --------
    >>> from wafer_lib.models.trajectory import scan_trajectory
    >>> run = learning_trial(StageA(), scan_trajectory(), seed=0)
    >>> run(np.zeros(1228)).shape
    (1228,)
    """
    if not isinstance(machine, StageA):
        raise ValueError(f"machine must be a StageA, got {machine!r}")
    start = _check_seed(seed)
    count = [0]

    def run_trial(u_ff: NDArray[np.float64]) -> NDArray[np.float64]:
        trial = machine.run(reference, u_ff, seed=start + count[0])
        count[0] += 1
        return trial.error

    return run_trial


def run_ilc_experiment(
    machine: StageA,
    reference: Trajectory,
    law: LearningLaw,
    iterations: int,
    u0: ArrayLike | None = None,
    *,
    base: ArrayLike | None = None,
    seed: int = 0,
    divergence_factor: float = DIVERGENCE_FACTOR,
) -> IlcResult:
    """Return the result of ``iterations`` ILC cycles of ``law`` on ``machine``.

    Parameters
    ----------
    machine : StageA
        The machine, seen only through ``StageA.run``.
    reference : Trajectory
        The repeated reference, N samples.
    law : PTypeLaw, InverseModelLaw or NormOptimalLaw
        The learning law (on the nominal model), e.g. from :func:`ilc_law`.
    iterations : int
        Learning updates L >= 1 (L + 1 trials: trial 0 with ``u0``).
    u0 : array_like, shape (N,), optional
        Initial learned part of the feedforward; zeros if omitted.
    base : array_like, shape (N,), optional
        Fixed feedforward added in every trial (e.g.
        :func:`wafer_lib.models.nominal_a.nominal_feedforward`); zeros if omitted. The law learns
        only
        the correction :math:`\\delta u = u_f - u_{base}`, so its Q-filter acts on the
        correction, not on the model feedforward (see Notes).
    seed : int
        Seed of trial 0, >= 0; trial k uses ``seed + k``.
    divergence_factor : float
        Stop when :math:`\\|e_k\\|_2 >` factor :math:`\\|e_0\\|_2` (> 1).

    Returns
    -------
    IlcResult
        ``u_ff[k]`` (the whole feedforward applied, base included) and ``error_norms[k]`` of
        every trial run (finite only; the run stops at divergence, see ``diverged_at``).
        No certificate is attached (dense certificates cost O(N^2) memory and O(N^3) time;
        compute them at small N with :func:`wafer_lib.methods.ilc.convergence_certificate`).

    Notes
    -----
    Trial k applies :math:`u_{f,k} = u_{base} + \\delta u_k` and measures
    :math:`e_k = r - y_k` (Eqs 8-9); the law updates
    :math:`\\delta u_{k+1} = Q(\\delta u_k + L e_k)` (Eqs 12, 16-17) in O(N) by filtering.
    With ``base`` = 0 this is Eq 17 on the whole signal. The zero-phase Q of
    :func:`wafer_lib.methods.ilc.q_filter` pulls both ends of what it filters towards zero; on a
    scan
    that ends at constant velocity, filtering the whole feedforward cuts its last samples
    (about 0.1 V, the damping force) and adds error and high-frequency effort at the end of
    the scan, which filtering only the learned correction avoids (measured in the ILC
    chapter).

    Examples
    --------
    >>> from wafer_lib.models.trajectory import scan_trajectory
    >>> traj, model = scan_trajectory(), NominalModelA()
    >>> law = ilc_law("norm_optimal", model, traj.n, q_cutoff_hz=500.0)
    >>> res = run_ilc_experiment(StageA(), traj, law, 2)
    >>> res.error_norms.shape, bool(res.error_norms[2] < 1e-3 * res.error_norms[0])
    ((3,), True)
    """
    iters = _checks.positive_int("iterations", iterations)
    if not isinstance(law, (PTypeLaw, InverseModelLaw, NormOptimalLaw)):
        raise ValueError(f"law must be a learning law of wafer_lib.methods.ilc, got {law!r}")
    if not isinstance(reference, Trajectory):
        raise ValueError(f"reference must be a Trajectory, got {reference!r}")
    u = np.zeros(reference.n) if u0 is None else _checks.finite_array("u0", u0)
    b = np.zeros(reference.n) if base is None else _checks.finite_array("base", base)
    _checks.same_length(reference=reference.position, u0=u, base=b)
    run_trial = learning_trial(machine, reference, seed)
    res = run_ilc(lambda du: run_trial(b + du), law, iters, u,
                  divergence_factor=divergence_factor, certify=False)  # fmt: skip
    return dataclasses.replace(res, u_ff=res.u_ff + b[None, :])


def evaluation_trials(
    machine: StageA, reference: Trajectory, u_ff: ArrayLike, seed: int = 0, count: int = 5
) -> list[Trial]:
    """Return the trials of ``u_ff`` on the evaluation seeds ``evaluation_seeds(seed, count)``.

    Examples
    --------
    >>> from wafer_lib.models.trajectory import scan_trajectory
    >>> len(evaluation_trials(StageA(), scan_trajectory(), np.zeros(1228), count=2))
    2
    """
    u = _checks.finite_array("u_ff", u_ff)
    return [machine.run(reference, u, seed=s) for s in evaluation_seeds(seed, count)]


def evaluate_feedforward(
    machine: StageA,
    reference: Trajectory,
    u_ff: ArrayLike,
    seed: int = 0,
    *,
    count: int = 5,
    bandwidth: float | None = None,
) -> dict[str, float]:
    """Return paper A's metrics 1-7 of ``u_ff`` averaged over the evaluation seeds.

    Parameters
    ----------
    machine : StageA
        The machine (the comparison machine in the book).
    reference : Trajectory
        Reference of the evaluation trials.
    u_ff : array_like, shape (N,)
        Feedforward to evaluate.
    seed : int
        Run seed; trials use :func:`wafer_lib.experiments.protocol.evaluation_seeds` ``(seed,
        count)``.
    count : int
        Number of evaluation trials, >= 1.
    bandwidth : float, optional
        omega_B (rad/s); default :func:`wafer_lib.experiments.protocol.nominal_bandwidth`.

    Returns
    -------
    dict of str to float
        :func:`wafer_lib.experiments.protocol.mean_metrics`: means, ``<key>_std``,
        ``evaluation_trials``.

    Examples
    --------
    >>> from wafer_lib.models.trajectory import scan_trajectory
    >>> m = evaluate_feedforward(StageA(), scan_trajectory(), np.zeros(1228), count=2)
    >>> m["evaluation_trials"], m["peak_effort_ff"]
    (2, 0.0)
    """
    w_b = nominal_bandwidth() if bandwidth is None else _checks.positive("bandwidth", bandwidth)
    trials = evaluation_trials(machine, reference, u_ff, seed, count)
    return mean_metrics(trials, reference.profile.scan_velocity, w_b)


def feedforward_for_reference(
    u_ff: ArrayLike, learned_reference: Trajectory, new_reference: Trajectory
) -> NDArray[np.float64]:
    """Return the learned feedforward to use on a new reference: the same signal, reused.

    Parameters
    ----------
    u_ff : array_like, shape (N,)
        Feedforward learned by ILC on ``learned_reference``.
    learned_reference : Trajectory
        The reference it was learned on (N samples).
    new_reference : Trajectory
        The new reference (M samples, same Ts).

    Returns
    -------
    ndarray, shape (M,)
        ``u_ff`` sample by sample; cut to M samples, or extended by holding its last value.

    Notes
    -----
    ILC learns a signal, not a controller (paper A, Comparison: "in ILC, the feedforward
    signal is only valid for one particular trajectory"). Nothing in it scales with a new
    scan velocity, so it is reused unchanged; the comparison shows what that costs.

    Examples
    --------
    >>> from wafer_lib.models.trajectory import ScanProfile, scan_trajectory
    >>> a = scan_trajectory()
    >>> b = scan_trajectory(ScanProfile(scan_velocity=0.25, scan_duration=0.2))
    >>> feedforward_for_reference(np.arange(a.n, dtype=float), a, b)[[0, -1]].tolist()
    [0.0, 727.0]
    """
    u = _checks.finite_array("u_ff", u_ff)
    _checks.same_length(u_ff=u, learned_reference=learned_reference.position)
    if not np.isclose(new_reference.Ts, learned_reference.Ts, rtol=1e-12, atol=0.0):
        raise ValueError(
            f"new_reference.Ts must equal the learned reference's Ts={learned_reference.Ts!r}, "
            f"got {new_reference.Ts!r}"
        )
    m = new_reference.n
    if m <= u.size:
        return u[:m].copy()
    return np.concatenate([u, np.full(m - u.size, u[-1])])


def operation_count(law: LearningLaw, n_samples: int, iterations: int) -> OperationCount:
    """Return the scalar additions and multiplications of ``iterations`` learning cycles.

    Paper A, Table 1, row 8, counted from the code of :mod:`wafer_lib.methods.ilc`.

    Parameters
    ----------
    law : PTypeLaw, InverseModelLaw or NormOptimalLaw
        The law.
    n_samples : int
        Trial length N, > n_d.
    iterations : int
        Learning cycles L, >= 0.

    Returns
    -------
    OperationCount
        ``per_iteration``: one ``law.update`` on one trial, with M = N - n_d updated samples
        and n states of the delay-compensated model:

        * P-type (Eq 12): :math:`\\alpha e` and the addition, :math:`2M`;
        * inverse model: the causal inverse filter (:math:`2n^2 + 3n + 1` per sample), the
          gain and the addition: :math:`(2n^2 + 3n + 3) M`;
        * norm-optimal: costate sweep (:math:`2n^2 + 6n + 5`) and forward sweep
          (:math:`2n^2 + 3n`) per sample, and the addition: :math:`(4n^2 + 9n + 6) M`;
        * a Q-filter adds two passes of ``sosfilt``: :math:`2 \\cdot 9 \\cdot n_{sos} N`.

        ``offline``: the one-off work before the first update, 0 for P-type and
        inverse-model laws; for norm-optimal, per step of the backward Riccati recursion of
        :func:`wafer_lib.methods.ilc.norm_optimal_law`: :math:`P B` (:math:`2n^2`), :math:`G`
        (:math:`2n + 1`), :math:`a_j` (:math:`2n^2 + 2n`), :math:`K_j` and :math:`1/G`
        (:math:`n + 1`), :math:`A^T P A` (:math:`4n^3`), the two outer products and sums
        (:math:`6n^2`) and the symmetrisation (:math:`2n^2`): about
        :math:`(4n^3 + 12n^2 + 5n + 2) M` (leading terms of each product).

        ``iterations``: L. Monitoring (the error norm) is not counted.

    Notes
    -----
    Paper A counts :math:`2N` per iteration for ILC (Table 1, row 8, :math:`2NL` in total):
    the P-type law without Q.

    Examples
    --------
    >>> c = operation_count(ilc_law("p_type", NominalModelA(), 100), 100, 9)
    >>> c.per_iteration, c.offline, c.total
    (198, 0, 1782)
    """
    n = _checks.positive_int("n_samples", n_samples)
    if n <= law.n_d:
        raise ValueError(f"n_samples must be > n_d = {law.n_d}, got {n_samples!r}")
    if isinstance(iterations, bool) or not isinstance(iterations, (int, np.integer)):
        raise ValueError(f"iterations must be an integer >= 0, got {iterations!r}")
    if iterations < 0:
        raise ValueError(f"iterations must be an integer >= 0, got {iterations!r}")
    m_len = n - law.n_d
    offline = 0
    if isinstance(law, PTypeLaw):
        ops = 2 * m_len
    elif isinstance(law, InverseModelLaw):
        k = law.inverse.n_states
        ops = (2 * k * k + 3 * k + 3) * m_len
    elif isinstance(law, NormOptimalLaw):
        k = law.model.n_states
        ops = (4 * k * k + 9 * k + 6) * m_len
        offline = (4 * k**3 + 12 * k**2 + 5 * k + 2) * m_len
    else:
        raise ValueError(f"law must be a learning law of wafer_lib.methods.ilc, got {law!r}")
    if law.q is not None:
        ops += 2 * SOS_OPERATIONS * law.q.sos.shape[0] * n
    return OperationCount(per_iteration=int(ops), offline=int(offline), iterations=int(iterations))


def iteration_frequency_response(
    law: LearningLaw, f_hz: ArrayLike, system: object | None = None
) -> NDArray[np.complex128]:
    """Return the stationary iteration response Q_eff (1 - H L_eff) on a grid (N -> inf).

    Parameters
    ----------
    law : PTypeLaw, InverseModelLaw or NormOptimalLaw
        The law (its ``frequency_responses``).
    f_hz : array_like, shape (F,)
        Frequencies in Hz, in [0, Nyquist].
    system : control system, optional
        Plant H the law runs on; default the law's nominal model.

    Returns
    -------
    ndarray of complex, shape (F,)
        Its modulus above 1 at a frequency means that component of the error grows from
        trial to trial (for long trials), whatever the spectral radius of the lifted matrix.

    Notes
    -----
    For P-type ILC (Eq 12) :math:`L_{eff} = \\alpha z^{n_d}`, so
    :math:`|1 - \\alpha z^{n_d} H_{u_f}| < 1` needs :math:`\\mathrm{Re}(z^{n_d} H_{u_f}) > 0`
    (for small :math:`\\alpha`): where the real part is negative no gain converges
    monotonically.

    Examples
    --------
    >>> law = ilc_law("inverse", NominalModelA(), 100)
    >>> round(float(abs(iteration_frequency_response(law, [10.0])[0])), 9)
    0.0
    """
    f = _checks.finite_array("f_hz", f_hz)
    plant = law.model if system is None else state_space_matrices(system)
    omega = 2.0 * np.pi * f
    q_eff, l_eff = law.frequency_responses(omega)
    return q_eff * (1.0 - frequency_response(plant, omega) * l_eff)


def lifted_sigma_max(operator: Callable[[NDArray[np.float64]], ArrayLike], n_samples: int) -> float:
    """Return the largest singular value of the N x N matrix of a linear signal operator.

    Parameters
    ----------
    operator : callable
        Linear map of an (N,) signal to an (N,) signal (e.g. ``QFilter.apply``).
    n_samples : int
        N, 1 <= N <= 3000 (the matrix is formed densely, column by column).

    Returns
    -------
    float
        :math:`\\bar\\sigma` of the lifted matrix: above 1, the operator can amplify a signal
        in the 2-norm (a Q-filter of Eq 17 that does so can make the ILC grow).

    Examples
    --------
    >>> lifted_sigma_max(lambda x: 0.5 * x, 10)
    0.5
    """
    n = _checks.positive_int("n_samples", n_samples)
    if n > 3000:
        raise ValueError(f"n_samples must be <= 3000 for a dense matrix, got {n_samples!r}")
    eye = np.eye(n)
    mat = np.column_stack([np.asarray(operator(eye[:, i]), dtype=float) for i in range(n)])
    return float(np.linalg.norm(mat, 2))


def filtfilt_operator(
    cutoff_hz: float, dt: float, order: int = 4, padtype: str | None = "odd"
) -> Callable[[NDArray[np.float64]], NDArray[np.float64]]:
    """Return ``x -> scipy.signal.filtfilt(b, a, x, padtype=padtype)`` for a Butterworth filter.

    The zero-phase filter most code uses; its edge padding makes the lifted matrix
    non-contractive (compare with :func:`lifted_sigma_max` of
    :meth:`wafer_lib.methods.ilc.QFilter.apply`).

    Parameters
    ----------
    cutoff_hz, dt, order :
        As :func:`wafer_lib.methods.ilc.q_filter`.
    padtype : {"odd", "even", "constant", None}
        scipy's padding (``"odd"`` is its default).

    Examples
    --------
    >>> op = filtfilt_operator(100.0, 4e-4)
    >>> round(float(op(np.ones(200))[100]), 6)
    1.0
    """
    q = q_filter(cutoff_hz, dt, order)  # validates the parameters
    if padtype is not None:
        _checks.one_of("padtype", padtype, ("odd", "even", "constant"))
    b, a = scipy.signal.butter(q.order, q.cutoff_hz, fs=1.0 / q.dt)

    def apply(x: NDArray[np.float64]) -> NDArray[np.float64]:
        return scipy.signal.filtfilt(b, a, np.asarray(x, dtype=float), padtype=padtype)

    return apply


def band_energy_above(u: ArrayLike, Ts: float, f_low_hz: float) -> float:
    """Return the energy of ``u`` between ``f_low_hz`` and Nyquist (V^2 s for a voltage).

    Parameters
    ----------
    u : array_like, shape (N,)
        Signal, e.g. a learned feedforward.
    Ts : float
        Sampling time (s).
    f_low_hz : float
        Lower band edge (Hz), in [0, Nyquist].

    Returns
    -------
    float
        :func:`wafer_lib.evaluation.metrics.band_energy` over :math:`[2\\pi f_{low}, \\pi/T_s]`
        (endpoint-detrended DFT, as metric 6).

    Examples
    --------
    >>> k = np.arange(1000)
    >>> u = (-1.0) ** k * np.sin(np.pi * k / 999) ** 2  # a Nyquist tone, zero at both ends
    >>> band_energy_above(u, 4e-4, 1000.0) > 0.99 * band_energy_above(u, 4e-4, 0.0)
    True
    """
    ts = _checks.positive("Ts", Ts)
    f_low = _checks.in_range("f_low_hz", f_low_hz, 0.0, 0.5 / ts, closed=True)
    return float(band_energy(u, ts, 2.0 * np.pi * f_low, np.pi / ts))


def error_norm_spread(
    machine: StageA, reference: Trajectory, u_ff: ArrayLike, seeds: Sequence[int]
) -> tuple[float, float]:
    """Return the mean and standard deviation of ||e||_2 over trials with the same u_ff.

    Parameters
    ----------
    machine : StageA
        The machine.
    reference : Trajectory
        The reference.
    u_ff : array_like, shape (N,)
        Fixed feedforward.
    seeds : sequence of int
        At least two seeds (distinct noise and disturbance realisations).

    Returns
    -------
    tuple of float
        ``(mean, std)`` (ddof=1): the scatter of the error norm that no learning can remove
        (noise and non-repeating disturbance); the tolerance of a "non-increasing" check.

    Examples
    --------
    >>> from wafer_lib.models.trajectory import scan_trajectory
    >>> mean, std = error_norm_spread(StageA(), scan_trajectory(), np.zeros(1228), [1, 2, 3])
    >>> std < 1e-2 * mean
    True
    """
    u = _checks.finite_array("u_ff", u_ff)
    seeds = list(seeds)
    if len(seeds) < 2:
        raise ValueError(f"seeds must hold at least two seeds, got {seeds!r}")
    norms = np.array([np.linalg.norm(machine.run(reference, u, seed=s).error) for s in seeds])
    return float(np.mean(norms)), float(np.std(norms, ddof=1))


def _check_seed(seed: int) -> int:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    return int(seed)
