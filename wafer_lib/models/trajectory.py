"""Scan reference trajectories with per-sample phase labels (paper A, Fig 2).

The wafer-scan reference of paper A (Fig 2) has two phases after standstill: an acceleration
to the scan velocity ``v = 0.1875 m/s`` and a constant-velocity scan. The paper does not give
the acceleration profile; it reports a peak feedforward effort of 2.44 V (Table 1, row 7b),
which through ``u = (m a + b v) / k`` with the plant of Eq (2) (``m = 5.3``, ``b = 7.2``,
``k = 11.7``) implies a peak acceleration near 5.1-5.3 m/s^2.

This module uses a smooth, jerk-limited profile: the acceleration is a raised-sine pulse

.. math::

    a(\\tau) = a_{max} \\sin^2(\\pi \\tau / T_a), \\qquad 0 \\le \\tau \\le T_a,

whose jerk :math:`j = a_{max} (\\pi/T_a) \\sin(2\\pi\\tau/T_a)` is continuous and zero at both
ends, so no derivative of the reference up to jerk jumps. Reaching ``v`` requires
:math:`a_{max} T_a / 2 = v`, so the acceleration duration sets the peak acceleration:
:math:`a_{max} = 2 v / T_a`. The default ``T_a = 0.0712 s`` (178 samples) gives
``a_max = 5.27 m/s^2`` and a peak of ``(m a + b v)/k`` of 2.444 V, next to the paper's 2.44 V.

Every sample carries a phase label, one of :data:`PHASES`, so that metrics can select the
acceleration or the scan window.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wafer_lib import _checks

__all__ = ["MAX_SAMPLES", "PHASES", "ScanProfile", "Trajectory", "scan_trajectory", "profile_at"]

#: The phase labels of a scan trajectory, in time order.
PHASES: tuple[str, ...] = ("rest", "acceleration", "scan")

#: The most samples a trajectory may have: 2,000,000 (800 s at paper A's 0.4 ms). A trial
#: records about ten signals of N float64 values (16 MB each at this limit), a learning run
#: keeps one input per trial and the O(N) lifted operators work on arrays of N, so a longer
#: trajectory is a memory problem (and almost surely a duration typed in the wrong unit)
#: before it is a result. It is twice the longest trial of the benchmarks (1,000,000
#: samples); the dense N x N lifted matrices have their own, far lower, limits.
MAX_SAMPLES: int = 2_000_000


@dataclass(frozen=True)
class ScanProfile:
    """Durations and velocity of a paper A scan (Fig 2); all in SI units.

    Raises
    ------
    ValueError
        If a duration, the velocity or ``Ts`` is out of range (naming it), the acceleration
        spans fewer than two samples, or the trajectory would have more than
        :data:`MAX_SAMPLES` samples (naming the durations and the resulting N).
    """

    scan_velocity: float = 0.1875  # v (m/s), paper A, Problem Formulation
    rest_duration: float = 0.02  # standstill before the acceleration starts (s)
    acceleration_duration: float = 0.0712  # T_a (s); peak acceleration is 2 v / T_a
    scan_duration: float = 0.4  # constant-velocity scan (s)
    Ts: float = 4e-4  # sampling time (s), paper A below Eq (3)

    def __post_init__(self) -> None:
        _checks.positive("scan_velocity", self.scan_velocity)
        _checks.nonnegative("rest_duration", self.rest_duration)
        _checks.positive("acceleration_duration", self.acceleration_duration)
        _checks.positive("scan_duration", self.scan_duration)
        _checks.positive("Ts", self.Ts)
        if self.acceleration_duration < 2 * self.Ts:
            raise ValueError(
                f"acceleration_duration must span at least two samples (>= {2 * self.Ts}), "
                f"got {self.acceleration_duration!r}"
            )
        n = self.duration / self.Ts  # a float: no overflow before the check
        if not (math.isfinite(n) and round(n) <= MAX_SAMPLES):  # round(n) is n_samples
            raise ValueError(
                f"rest_duration + acceleration_duration + scan_duration = "
                f"{self.rest_duration!r} + {self.acceleration_duration!r} + "
                f"{self.scan_duration!r} = {self.duration:g} s at Ts = {self.Ts!r} s gives "
                f"N = {n:,.0f} samples; at most MAX_SAMPLES = {MAX_SAMPLES:,} are allowed "
                f"({MAX_SAMPLES * self.Ts:g} s at this Ts): shorten the durations (in s) or "
                f"raise Ts"
            )

    @property
    def peak_acceleration(self) -> float:
        """Peak acceleration ``2 v / T_a`` of the raised-sine pulse (m/s^2)."""
        return 2.0 * self.scan_velocity / self.acceleration_duration

    @property
    def duration(self) -> float:
        """Total duration of the trajectory (s)."""
        return self.rest_duration + self.acceleration_duration + self.scan_duration

    @property
    def n_samples(self) -> int:
        """Number of samples ``round(duration / Ts)``; sample k is at time ``k Ts``."""
        return int(round(self.duration / self.Ts))


@dataclass(frozen=True)
class Trajectory:
    """A sampled reference with its derivatives and phase labels; arrays have shape (N,)."""

    t: NDArray[np.float64]  # sample times k Ts (s)
    position: NDArray[np.float64]  # reference r (m)
    velocity: NDArray[np.float64]  # dr/dt (m/s)
    acceleration: NDArray[np.float64]  # d2r/dt2 (m/s^2)
    jerk: NDArray[np.float64]  # d3r/dt3 (m/s^3)
    phase: NDArray[np.str_]  # one of PHASES per sample
    profile: ScanProfile  # the profile the samples were drawn from

    @property
    def Ts(self) -> float:
        """Sampling time (s)."""
        return self.profile.Ts

    @property
    def n(self) -> int:
        """Number of samples N."""
        return int(self.t.size)

    def mask(self, phase: str) -> NDArray[np.bool_]:
        """Boolean mask of the samples in ``phase`` (one of :data:`PHASES`)."""
        _checks.one_of("phase", phase, PHASES)
        return self.phase == phase


def scan_trajectory(profile: ScanProfile | None = None) -> Trajectory:
    """Return the sampled scan reference of paper A's Fig 2.

    Parameters
    ----------
    profile : ScanProfile, optional
        Durations, scan velocity and sampling time; the defaults of :class:`ScanProfile`.

    Returns
    -------
    Trajectory
        Samples at ``t_k = k Ts``, ``k = 0 .. N-1``. Sample k is labelled ``"rest"`` while
        ``t_k`` precedes the acceleration, ``"acceleration"`` while
        ``t_rest <= t_k < t_rest + T_a`` and ``"scan"`` after.

    Notes
    -----
    Position, velocity, acceleration and jerk are the closed-form integrals and derivative of
    the raised-sine acceleration pulse (module docstring); they are exact at every sample.

    Examples
    --------
    >>> traj = scan_trajectory()
    >>> traj.n, round(traj.profile.peak_acceleration, 3)
    (1228, 5.267)
    >>> round(float(traj.velocity[-1]), 6), sorted(set(traj.phase.tolist()))
    (0.1875, ['acceleration', 'rest', 'scan'])
    """
    profile = ScanProfile() if profile is None else profile
    t = np.arange(profile.n_samples) * profile.Ts
    pos, vel, acc, jerk = profile_at(profile, t)
    phase = np.full(t.size, "scan", dtype="<U12")
    t_acc_end = profile.rest_duration + profile.acceleration_duration
    # A half-sample tolerance keeps labels stable against rounding of k * Ts.
    eps = 1e-9 * profile.Ts
    phase[t < t_acc_end - eps] = "acceleration"
    phase[t < profile.rest_duration - eps] = "rest"
    for a in (t, pos, vel, acc, jerk, phase):
        a.flags.writeable = False  # shared, not copied, by the trials run on this reference
    return Trajectory(t, pos, vel, acc, jerk, phase, profile)


def profile_at(
    profile: ScanProfile, t: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Evaluate the continuous reference at arbitrary times.

    Parameters
    ----------
    profile : ScanProfile
        The scan profile.
    t : array_like, shape (M,)
        Times (s); times before 0 are at rest, times beyond the end continue the scan.

    Returns
    -------
    position, velocity, acceleration, jerk : ndarray, shape (M,)
        The reference and its first three derivatives at ``t`` (m, m/s, m/s^2, m/s^3).

    Examples
    --------
    >>> p = ScanProfile()
    >>> _, v, a, _ = profile_at(p, [p.rest_duration + p.acceleration_duration / 2])
    >>> round(float(v[0]), 6), round(float(a[0]), 3)
    (0.09375, 5.267)
    """
    t = _checks.finite_array("t", np.atleast_1d(np.asarray(t, dtype=float)))
    T = profile.acceleration_duration
    amax = profile.peak_acceleration
    tau = np.clip(t - profile.rest_duration, 0.0, None)
    in_acc = tau < T
    ta = np.minimum(tau, T)
    w = 2.0 * np.pi / T
    acc = np.where(in_acc, amax * np.sin(np.pi * ta / T) ** 2, 0.0)
    jerk = np.where(in_acc, amax * (np.pi / T) * np.sin(w * ta), 0.0)
    vel_acc = amax * (ta / 2.0 - np.sin(w * ta) / (2.0 * w))
    pos_acc = amax * (ta**2 / 4.0 + (np.cos(w * ta) - 1.0) / (2.0 * w**2))
    extra = tau - ta  # time spent in the scan beyond the acceleration
    vel = np.where(in_acc, vel_acc, profile.scan_velocity)
    pos = pos_acc + profile.scan_velocity * extra
    return pos, vel, acc, jerk
