"""The simulated truth: the machines the methods are tried on.

A machine answers experiments the way a real stage would, and keeps its parameters private:

- :mod:`~wafer_lib.machines.stage_a`: paper A's stage (Eqs 1-5: mass, damping, motor constant,
  force ripple, noise, optional resonance and delay), :class:`~wafer_lib.machines.stage_a.StageA`
  runs trials and returns :class:`wafer_lib.models.data.Trial` records;
- :mod:`~wafer_lib.machines.stage_b`: paper B's short-stroke stage (rigid body, modes, delay,
  pump disturbances); :class:`~wafer_lib.machines.stage_b.StageB` runs experiments, FRF
  excitations, and counts its own unstable and tripped experiments;
- :mod:`~wafer_lib.machines.loop`: the exact sampled closed loop both are simulated with
  (zero-order hold, compiled with numba).

May import: :mod:`wafer_lib.models`. Nothing under :mod:`wafer_lib.methods` imports this package
(``tests/test_architecture.py``).
"""

from wafer_lib import _lazy

__all__ = ["stage_a", "stage_b", "loop"]


__getattr__, __dir__ = _lazy.submodules(__name__, __all__, globals())
