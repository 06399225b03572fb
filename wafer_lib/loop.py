"""The sampled closed-loop trial: an exact discrete-time loop run sample by sample, compiled.

One trial of paper A's 2-DOF scheme (Fig 1): at every sample k the sensor reads
``y_m = C x_p + n``, the controller computes ``u_c`` from ``e = r - y_m``, the applied voltage is
``u = u_c + u_f`` (delayed by ``delay`` samples if the machine has an input delay), the force
ripple ``d`` of Eq (5) is evaluated at the true position and applied voltage, and the ZOH
plant and controller states advance exactly:

.. math::

    x_p[k+1] = A_p x_p[k] + B_u u[k] + B_f (d[k] + f[k]), \\qquad
    x_c[k+1] = A_c x_c[k] + B_c e[k], \\qquad u_c[k] = C_c x_c[k] + D_c e[k].

There is no integration error: ``A_p, B_u, B_f`` are the exact zero-order-hold matrices. The
ripple makes the loop nonlinear, so it cannot be run as one linear filter; the per-sample loop
is compiled with numba (``cache=True``), which makes a 10,000-sample trial take a fraction
of a millisecond once compiled (the stage_a chapter prints the measured time).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

from wafer_lib import _checks
from wafer_lib.trajectory import Trajectory

__all__ = ["SampledLoop", "Trial", "simulate_loop"]


@dataclass(frozen=True)
class SampledLoop:
    """Matrices and nonlinearity of one sampled loop; built by a machine, not by methods."""

    Ap: NDArray[np.float64]  # plant state matrix (n, n), exact ZOH
    Bu: NDArray[np.float64]  # plant input vector for the voltage u (n,)
    Bf: NDArray[np.float64]  # plant input vector for the disturbance force (n,)
    Cy: NDArray[np.float64]  # measured-output row (n,)
    Cpos: NDArray[np.float64]  # row giving the true position that sets the ripple phase (n,)
    Ac: NDArray[np.float64]  # controller state matrix (m, m)
    Bc: NDArray[np.float64]  # controller input vector (m,)
    Cc: NDArray[np.float64]  # controller output row (m,)
    Dc: float  # controller feedthrough
    delay: int  # input delay in samples (>= 0)
    ripple_wavenumber: float  # 2 pi / P (rad/m)
    ripple_cos: NDArray[np.float64]  # A_k (N/V, or N if not current dependent)
    ripple_sin: NDArray[np.float64]  # B_k
    ripple_current_dependent: bool  # Eq (5) if True, Eq (4) if False
    Ts: float  # sampling time (s)


@dataclass(frozen=True)
class Trial:
    """What a machine records in one trial; arrays have shape (N,), SI units."""

    t: NDArray[np.float64]  # sample times (s)
    reference: NDArray[np.float64]  # r (m)
    output: NDArray[np.float64]  # measured position y (m)
    error: NDArray[np.float64]  # e = r - y (m)
    u_fb: NDArray[np.float64]  # feedback effort u_c (V)
    u_ff: NDArray[np.float64]  # feedforward effort u_f (V)
    phase: NDArray[np.str_]  # phase label per sample (trajectory.PHASES)
    Ts: float  # sampling time (s)

    @property
    def u(self) -> NDArray[np.float64]:
        """Total control effort ``u_fb + u_ff`` (V) before any input delay."""
        return self.u_fb + self.u_ff

    def as_arrays(self) -> dict[str, NDArray]:
        """The signals as a dict of arrays, e.g. for ``numpy.savez``."""
        return {
            "t": self.t, "reference": self.reference, "output": self.output,
            "error": self.error, "u_fb": self.u_fb, "u_ff": self.u_ff, "phase": self.phase,
        }


def simulate_loop(
    loop: SampledLoop,
    reference: Trajectory,
    feedforward: NDArray[np.float64],
    noise: NDArray[np.float64],
    force: NDArray[np.float64],
) -> Trial:
    """Run one trial of ``loop`` and return the recorded signals.

    Parameters
    ----------
    loop : SampledLoop
        The machine's loop (built by e.g. :class:`wafer_lib.stage_a.StageA`).
    reference : Trajectory
        Reference r, shape (N,).
    feedforward : ndarray, shape (N,)
        Feedforward voltage u_f[k], held over sample k.
    noise : ndarray, shape (N,)
        Measurement noise added to the sensed position (m).
    force : ndarray, shape (N,)
        Non-repeating force disturbance added to the ripple (N), held over sample k.

    Returns
    -------
    Trial
        The recorded signals; the loop starts at rest with zero states.
    """
    r = _checks.finite_array("reference", reference.position)
    u_ff = _checks.finite_array("feedforward", feedforward)
    n = _checks.finite_array("noise", noise)
    f = _checks.finite_array("force", force)
    _checks.same_length(reference=r, feedforward=u_ff, noise=n, force=f)
    y, e, u_fb = _run_kernel(loop, r, u_ff, n, f)
    bad = ~np.isfinite(y)
    if bad.any():
        raise FloatingPointError(
            f"the closed loop diverged: output non-finite from sample {np.flatnonzero(bad)[0]}"
        )
    return Trial(reference.t.copy(), r.copy(), y, e, u_fb, u_ff.copy(), reference.phase.copy(),
                 loop.Ts)


def _run_kernel(loop: SampledLoop, r, u_ff, noise, force):
    N = r.size
    y = np.empty(N)
    e = np.empty(N)
    u_fb = np.empty(N)
    _kernel(
        np.ascontiguousarray(loop.Ap), np.ascontiguousarray(loop.Bu),
        np.ascontiguousarray(loop.Bf), np.ascontiguousarray(loop.Cy),
        np.ascontiguousarray(loop.Cpos), np.ascontiguousarray(loop.Ac),
        np.ascontiguousarray(loop.Bc), np.ascontiguousarray(loop.Cc), float(loop.Dc),
        int(loop.delay), float(loop.ripple_wavenumber),
        np.ascontiguousarray(loop.ripple_cos, dtype=np.float64),
        np.ascontiguousarray(loop.ripple_sin, dtype=np.float64),
        bool(loop.ripple_current_dependent),
        r, u_ff, noise, force, y, e, u_fb,
    )
    return y, e, u_fb


@numba.njit(cache=True, fastmath=False)
def _kernel(Ap, Bu, Bf, Cy, Cpos, Ac, Bc, Cc, Dc, delay, wn, rc, rs, current_dep,
            r, u_ff, noise, force, y_out, e_out, ufb_out):  # pragma: no cover - compiled
    n = Ap.shape[0]
    m = Ac.shape[0]
    H = rc.shape[0]
    xp = np.zeros(n)
    xp_new = np.zeros(n)
    xc = np.zeros(m)
    xc_new = np.zeros(m)
    buf = np.zeros(delay + 1)  # ring buffer of applied voltages
    N = r.shape[0]
    for k in range(N):
        ym = noise[k]
        pos = 0.0
        for i in range(n):
            ym += Cy[i] * xp[i]
            pos += Cpos[i] * xp[i]
        ek = r[k] - ym
        uc = Dc * ek
        for i in range(m):
            uc += Cc[i] * xc[i]
        for i in range(m):
            acc = Bc[i] * ek
            for j in range(m):
                acc += Ac[i, j] * xc[j]
            xc_new[i] = acc
        for i in range(m):
            xc[i] = xc_new[i]
        buf[k % (delay + 1)] = uc + u_ff[k]
        ua = buf[(k + 1) % (delay + 1)] if k >= delay else 0.0
        rip = 0.0
        if H > 0:
            # Harmonics by the angle-addition recursion: two trig calls per sample.
            c1 = np.cos(wn * pos)
            s1 = np.sin(wn * pos)
            ch = c1
            sh = s1
            for h in range(H):
                rip += rc[h] * ch + rs[h] * sh
                ch, sh = ch * c1 - sh * s1, sh * c1 + ch * s1
        if current_dep:
            rip *= ua
        fk = rip + force[k]
        for i in range(n):
            acc = Bu[i] * ua + Bf[i] * fk
            for j in range(n):
                acc += Ap[i, j] * xp[j]
            xp_new[i] = acc
        for i in range(n):
            xp[i] = xp_new[i]
        y_out[k] = ym
        e_out[k] = ek
        ufb_out[k] = uc
    return 0
