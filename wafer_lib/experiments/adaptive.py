"""Paper A's adaptive feedforward on the simulated machine: what only the truth can say.

The law of :mod:`wafer_lib.methods.adaptive` never sees the machine's ripple or motor constant.
To judge what it learned, the chapter compares its estimates with the values that would cancel
the true ripple exactly; that comparison needs the machine's parameters, so it lives here, on
the experiments' side of the line (:func:`ideal_theta`).
"""

from __future__ import annotations

import numpy as np

from wafer_lib import _checks
from wafer_lib.machines.stage_a import RippleParams
from wafer_lib.models.nominal_a import GAIN

__all__ = ["ideal_theta"]


def ideal_theta(ripple: RippleParams, machine_gain: float, nominal_gain: float = GAIN):
    """Return the estimates that cancel ``ripple`` exactly: ``[k - k_true, -A_1, -B_1, ...]``.

    Parameters
    ----------
    ripple : RippleParams
        A ripple of Eq (5) (current dependent).
    machine_gain : float
        The true motor constant ``k_true`` (N/V).
    nominal_gain : float, optional
        The ``k`` the law uses in Eq (24) (N/V), the nominal model's 11.7.

    Returns
    -------
    ndarray, shape (2N+1,)
        ``theta*`` in the law's order ``[xi, A_1, B_1, ..., A_N, B_N]`` (N/V).

    Notes
    -----
    The machine (Eq 1 with Eq 5, ``d = +F_rip``) produces the force
    :math:`u\\,(k_{true} + R(y))`, :math:`R = \\sum A_i\\cos i\\omega y + B_i\\sin i\\omega y`.
    The law applies :math:`u = u_0 / (1 - \\theta^T\\phi/k)`, so the force equals the design
    force :math:`k\\,u_0` when :math:`\\theta^T\\phi = k - k_{true} - R` (with ``r = y``):

    .. math::

        \\theta^* = [k - k_{true},\\ -A_1,\\ -B_1,\\ \\dots,\\ -A_N,\\ -B_N].

    Equivalently :math:`k u_f = u\\,\\theta^T\\phi = -u R` cancels :math:`F_{rip} = u R`.
    This is the experiment's oracle: the law never reads it.

    Examples
    --------
    >>> ideal_theta(RippleParams(), GAIN).round(3).tolist()
    [0.0, -0.3, -0.15, -0.1, 0.05]
    """
    if not ripple.current_dependent:
        raise ValueError("ripple must be current dependent (Eq 5) for Eq (24), got Eq (4)")
    machine_gain = _checks.positive("machine_gain", machine_gain)
    nominal_gain = _checks.positive("nominal_gain", nominal_gain)
    out = [nominal_gain - machine_gain]
    for a, b in zip(ripple.cos_amplitudes, ripple.sin_amplitudes, strict=True):
        out += [-a, -b]
    return np.array(out) + 0.0
