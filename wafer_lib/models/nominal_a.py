"""Paper A's nominal model: what a tuning method may know about the stage (Eqs 1-3).

The identified model of Eq (2), ``P(s) = 11.7 / (5.3 s^2 + 7.2 s)``, with the PID of Eq (3)
and the sampling time ``Ts = 0.4 ms``, and the model-based feedforward built from it. The true
machine (:mod:`wafer_lib.machines.stage_a`) may differ from this model; the methods see only
this one. The physical constants the engineer knows (the model's m, b, k and the motor's
magnet pitch) are defined here once and used everywhere else.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import control as ct
import numpy as np
from numpy.typing import NDArray

from wafer_lib import _checks
from wafer_lib.models.pid import PIDParams, pid_discrete
from wafer_lib.models.trajectory import Trajectory

__all__ = [
    "MASS",
    "DAMPING",
    "GAIN",
    "TS",
    "MAGNET_PITCH",
    "NominalModelA",
    "nominal_feedforward",
    "rigid_body_matrices",
]

#: m of the identified model, Eq (2) (kg).
MASS: float = 5.3
#: b of the identified model, Eq (2) (N s/m).
DAMPING: float = 7.2
#: k of the identified model, Eq (2): motor and amplifier constant (N/V).
GAIN: float = 11.7
#: Sampling time (s), paper A below Eq (3).
TS: float = 4e-4
#: Magnet pitch P of the linear motor (m), from the motor data sheet; Eq (5)'s period in x.
MAGNET_PITCH: float = 0.024


@dataclass(frozen=True)
class NominalModelA:
    """What a tuning method may know: the model of Eq (2) and the feedback controller."""

    mass: float = MASS  # m of the identified model, Eq (2)
    damping: float = DAMPING  # b of the identified model, Eq (2)
    gain: float = GAIN  # k of the identified model, Eq (2)
    Ts: float = TS  # sampling time (s)
    controller: PIDParams = field(default_factory=PIDParams)  # the fixed PID of Eq (3)

    def __post_init__(self) -> None:
        _checks.positive("mass", self.mass)
        _checks.nonnegative("damping", self.damping)
        _checks.positive("gain", self.gain)
        _checks.positive("Ts", self.Ts)

    def plant_continuous(self) -> ct.TransferFunction:
        """``P(s) = k / (m s^2 + b s)`` of Eq (2), volts to metres."""
        return ct.tf([self.gain], [self.mass, self.damping, 0.0])

    def plant_discrete(self) -> ct.StateSpace:
        """The ZOH-sampled plant (exact), states ``[y, dy/dt]``, ``dt = Ts``."""
        A, B, C = rigid_body_matrices(self.mass, self.damping, self.gain)
        return ct.c2d(ct.ss(A, B[:, :1], C, 0.0), self.Ts, method="zoh")

    def controller_discrete(self) -> ct.StateSpace:
        """The Tustin-sampled PID of Eq (3) (see :mod:`wafer_lib.models.pid`)."""
        return pid_discrete(self.controller, self.Ts)

    def process_sensitivity(self) -> ct.StateSpace:
        """``H_uf = P / (1 + P C)`` of paper A Eq (11), feedforward to output, not simplified."""
        return ct.feedback(self.plant_discrete(), self.controller_discrete())

    def complementary_sensitivity(self) -> ct.StateSpace:
        """``H_r = P C / (1 + P C)`` of paper A Eq (10), reference to output."""
        return ct.feedback(self.plant_discrete() * self.controller_discrete(), 1)

    def sensitivity(self) -> ct.StateSpace:
        """``S = 1 / (1 + P C)``, reference to error ``e = r - y``."""
        return ct.feedback(
            ct.ss([], [], [], 1.0, self.Ts), self.plant_discrete() * self.controller_discrete()
        )


def nominal_feedforward(model: NominalModelA, reference: Trajectory) -> NDArray[np.float64]:
    """Return the model-based feedforward ``u_f = (m a + b v) / k``, timed for the ZOH.

    Parameters
    ----------
    model : NominalModelA
        The nominal model (m, b, k of Eq 2).
    reference : Trajectory
        The reference; its continuous profile is evaluated at the sample instants.

    Returns
    -------
    ndarray, shape (N,)
        Sample k holds the interval average of the continuous inverse over
        ``[t_k, t_{k+1}]``.

    Notes
    -----
    Integrating Eq (1) with d = 0 over one hold interval gives the exact relation

    .. math::

        k\\,u_k T_s = m\\,(\\dot r(t_{k+1}) - \\dot r(t_k)) + b\\,(r(t_{k+1}) - r(t_k)),

    so the held voltage that reproduces the reference's change of momentum over each sample
    is the interval average used here. Evaluating ``(m a + b v)/k`` at ``t_k`` instead lags
    the continuous reference by half a sample: on this stage that alone leaves about 0.5 um
    of error during the acceleration (measured in the tests).

    Examples
    --------
    >>> from wafer_lib.models.trajectory import scan_trajectory
    >>> u = nominal_feedforward(NominalModelA(), scan_trajectory())
    >>> round(float(u.max()), 2)
    2.44
    """
    from wafer_lib.models.trajectory import profile_at

    t_next = reference.t + reference.Ts
    r1, v1, _, _ = profile_at(reference.profile, t_next)
    dr = r1 - reference.position
    dv = v1 - reference.velocity
    return (model.mass * dv + model.damping * dr) / (model.gain * reference.Ts)


def rigid_body_matrices(mass: float, damping: float, gain: float):
    """Return ``A, B, C`` of Eq (1), ``m y" + b y' = k u + d``: states [y, dy/dt], inputs [u (V), d
    (N)].

    Examples
    --------
    >>> A, B, C = rigid_body_matrices(MASS, DAMPING, GAIN)
    >>> B[1].round(4).tolist()
    [2.2075, 0.1887]
    """
    A = np.array([[0.0, 1.0], [0.0, -damping / mass]])
    B = np.array([[0.0, 0.0], [gain / mass, 1.0 / mass]])
    C = np.array([[1.0, 0.0]])
    return A, B, C
