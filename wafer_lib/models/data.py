"""What a machine returns from one trial, and the interface of a law that runs inside it.

A real machine is reached through its experiments: it takes a reference, a feedforward and,
for an online law, a per-sample update rule, and it returns what its sensors and controller
logged. :class:`Trial` is that log (paper A's trials); :class:`OnlineLaw` is the rule a method
hands to the machine (paper A's adaptive feedforward, Eqs 22-26). Both sit here, on the
engineer's side of the line: a method builds an :class:`OnlineLaw` and reads :class:`Trial`
records without ever seeing the simulator (:mod:`wafer_lib.machines`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from wafer_lib import _checks

if TYPE_CHECKING:
    from wafer_lib.models.trajectory import Trajectory

__all__ = ["Trial", "OnlineLaw", "TrialMachine"]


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
    law_record: NDArray[np.float64] | None = field(default=None, repr=False)  # (N, record)
    law_state: NDArray[np.float64] | None = field(default=None, repr=False)  # final law state

    @property
    def u(self) -> NDArray[np.float64]:
        """Total control effort ``u_fb + u_ff`` (V) before any input delay."""
        return self.u_fb + self.u_ff

    def as_arrays(self) -> dict[str, NDArray]:
        """The signals as a dict of arrays, e.g. for ``numpy.savez``."""
        return {
            "t": self.t,
            "reference": self.reference,
            "output": self.output,
            "error": self.error,
            "u_fb": self.u_fb,
            "u_ff": self.u_ff,
            "phase": self.phase,
        }


@dataclass(frozen=True)
class OnlineLaw:
    """A feedforward law computed sample by sample inside the compiled loop (see module doc).

    ``step(params, state, k, r, y, u_c, u_f) -> u_ff`` must be a numba ``njit`` function of
    float64 arrays ``params`` (read only) and ``state`` (updated in place), the sample index
    ``k`` and the scalars of sample k; it returns the total non-feedback voltage ``u_ff[k]``.
    """

    step: Callable  # numba-compiled per-sample law (signature above)
    params: NDArray[np.float64]  # constant parameters of the law, 1-D
    state: NDArray[np.float64]  # initial state, 1-D (copied; the trial's run does not alter it)
    record: int = 0  # leading state entries stored per sample in Trial.law_record

    def __post_init__(self) -> None:
        if not hasattr(self.step, "py_func"):
            raise ValueError(f"step must be a numba njit function, got {self.step!r}")
        _checks.finite_array("params", self.params)
        s = _checks.finite_array("state", self.state)
        if isinstance(self.record, bool) or not isinstance(self.record, (int, np.integer)):
            raise ValueError(f"record must be an integer in [0, {s.size}], got {self.record!r}")
        if not 0 <= self.record <= s.size:
            raise ValueError(f"record must be an integer in [0, {s.size}], got {self.record!r}")


@runtime_checkable
class TrialMachine(Protocol):
    """What paper A's methods need of a machine: run a trial, return its :class:`Trial`.

    :class:`wafer_lib.machines.stage_a.StageA` is one; a user's own test bench (or a wrapper of a
    real stage) is another. ``run`` takes the reference, the fixed feedforward (V, shape (N,),
    or None for zeros), a seed for the trial's noise and optionally an :class:`OnlineLaw`.
    """

    @property
    def Ts(self) -> float:  # sampling time (s)
        ...

    def run(
        self,
        reference: Trajectory,
        feedforward: NDArray[np.float64] | None = None,
        *,
        seed: int = 0,
        online_law: OnlineLaw | None = None,
    ) -> Trial: ...
