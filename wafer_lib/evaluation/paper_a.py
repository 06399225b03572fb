"""Numbers and conclusions quoted in paper A, transcribed so the project needs no paper file.

Paper A: H. Stearns, S. Yu, B. Fine, S. Mishra, M. Tomizuka, "A comparative study of
feedforward tuning methods for wafer scanning systems". Everything here cites its section,
equation or table; nothing is computed from the paper at run time.

- :data:`PAPER_A` - the plant (Eq 2), the PID (Eq 3), ``Ts``, the scan velocity ``v`` and the
  iteration counts behind Table 1 (section "Comparison of feedforward control methods").
- :data:`TABLE_1` - Table 1, one :class:`Table1Column` per method (``"ilc"``, ``"ift"``,
  ``"adaptive"``), with the same keys as :func:`wafer_lib.evaluation.metrics.paper_a_metrics`, so a
  table can put the paper's value beside the computed one; :data:`TABLE_1_ROWS` gives each row's
  number, the paper's label and unit, and the unit of the computed value.
- :func:`operations_count` - evaluates the metric-8 formulas ``2NL``, ``(20N + 210)L``, ``40N``.
- :data:`CLAIMS` - the conclusions of the Comparison and Conclusion sections as short
  statements with stable ids; :func:`claim_holds` checks a rank claim against a set of values.

Units: the paper states m, s, V for rows 1-4 and 7 (as computed here), gives row 5 no unit
(the computed Eq (6) value is in rad/s) and labels row 6 "V^2" with the scaling of the
transform unstated (the computed Eq (7) value is in V^2 s). Rows 5 and 6 are therefore
comparable between methods, not in absolute value.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from types import MappingProxyType

from wafer_lib import _checks
from wafer_lib.models.nominal_a import DAMPING, GAIN, MASS, TS

__all__ = [
    "PaperAConstants",
    "PAPER_A",
    "Table1Row",
    "TABLE_1_ROWS",
    "Table1Column",
    "TABLE_1",
    "METHODS",
    "operations_count",
    "table_1_values",
    "Claim",
    "CLAIMS",
    "claim_holds",
]


@dataclass(frozen=True)
class PaperAConstants:
    """Plant, controller and scan constants quoted in paper A (section Problem Formulation)."""

    plant_numerator: tuple[float, ...] = (GAIN,)  # Eq (2): P(s) = 11.7 / (5.3 s^2 + 7.2 s)
    plant_denominator: tuple[float, ...] = (MASS, DAMPING, 0.0)  # Eq (2), descending powers of s
    mass: float = MASS  # m of Eq (1) as it appears in Eq (2)
    damping: float = DAMPING  # b of Eq (1) as it appears in Eq (2)
    gain: float = GAIN  # k (amplifier constant) of Eq (1) as it appears in Eq (2)
    pid_gain: float = 30000.0  # Eq (3): C(s) = 30000 (1 + 2/s + 0.012 s)
    pid_integral: float = 2.0  # Eq (3): coefficient of 1/s inside the bracket (1/s)
    pid_derivative: float = 0.012  # Eq (3): coefficient of s inside the bracket (s)
    Ts: float = TS  # sampling time (s), the sentence after Eq (3)
    scan_velocity: float = 0.1875  # v (m/s), "acceleration to a fixed velocity v = 0.1875 m/s"
    settling_fraction: float = 0.01  # metric 3: "velocity error to within 0.01v"
    ilc_iterations: int = 9  # Comparison: "results shown for ILC are from after 9 cycles"
    ift_iterations: int = 10  # Comparison: "the results for IFT are after 10 cycles"

    @property
    def pid_numerator(self) -> tuple[float, ...]:
        """Numerator of Eq (3) over ``s``: ``K (Td s^2 + s + Ki)``, descending powers."""
        k = self.pid_gain
        return (k * self.pid_derivative, k, k * self.pid_integral)

    @property
    def pid_denominator(self) -> tuple[float, ...]:
        """Denominator of Eq (3): ``s``."""
        return (1.0, 0.0)

    @property
    def nyquist(self) -> float:
        """Nyquist frequency ``pi / Ts`` (rad/s), the upper limit of Eqs (6)-(7)."""
        return math.pi / self.Ts


#: Paper A's constants (Eqs 2-3, Problem Formulation, Comparison section).
PAPER_A = PaperAConstants()


@dataclass(frozen=True)
class Table1Row:
    """One row of paper A Table 1: its number, the paper's label and units."""

    row: str = ""  # row number as printed ("1" .. "8", "6a", "7b")
    label: str = ""  # the row's label as printed in Table 1
    paper_unit: str = ""  # unit printed in Table 1 ("" where none is given)
    unit: str = ""  # SI unit of the value computed by wafer_lib.evaluation.metrics under this key


#: Rows of Table 1 keyed like :func:`wafer_lib.evaluation.metrics.paper_a_metrics`, plus
#: "operations".
TABLE_1_ROWS: Mapping[str, Table1Row] = MappingProxyType(
    {
        "peak_error_scan": Table1Row("1", "Peak error during scan phase", "m", "m"),
        "rms_error_scan": Table1Row("2", "RMS error during scan phase", "m", "m"),
        "settling_time": Table1Row("3", "Settling time", "s", "s"),
        # printed as "Peak error"; metric 4 of the metric list: "during acceleration phases"
        "peak_error_acceleration": Table1Row("4", "Peak error", "m", "m"),
        "mean_squared_sensitivity": Table1Row("5", "Mean squared sensitivity", "", "rad/s"),
        "energy_beyond_bandwidth": Table1Row(
            "6a", "Control effort energy beyond bandwidth (overall)", "V^2", "V^2 s"
        ),
        "energy_beyond_bandwidth_ff": Table1Row(
            "6b", "Control effort energy beyond bandwidth (ff only)", "V^2", "V^2 s"
        ),
        "peak_effort": Table1Row("7a", "Peak control effort (overall)", "V", "V"),
        "peak_effort_ff": Table1Row("7b", "Peak control effort (feedforward only)", "V", "V"),
        "operations": Table1Row(
            "8",
            "Computational complexity (number of operations): scalar additions and "
            "multiplications, N = number of samples, L = number of iterations",
            "",
            "",
        ),
    }
)


@dataclass(frozen=True)
class Table1Column:
    """One method's column of paper A Table 1, values as printed (units in TABLE_1_ROWS)."""

    method: str = ""  # column heading in Table 1 ("ILC", "IFT", "Adaptive")
    peak_error_scan: float = math.nan  # row 1 (m)
    rms_error_scan: float = math.nan  # row 2 (m)
    settling_time: float = math.nan  # row 3 (s)
    peak_error_acceleration: float = math.nan  # row 4 (m)
    mean_squared_sensitivity: float = math.nan  # row 5 (no unit given)
    energy_beyond_bandwidth: float = math.nan  # row 6a ("V^2", scaling unstated)
    energy_beyond_bandwidth_ff: float = math.nan  # row 6b ("V^2", scaling unstated)
    peak_effort: float = math.nan  # row 7a (V)
    peak_effort_ff: float = math.nan  # row 7b (V)
    operations: str = ""  # row 8, the paper's formula in N (samples) and L (iterations)
    iterations: int = 1  # iterations behind the column (Comparison section)

    def metrics(self) -> dict[str, float]:
        """Return rows 1-7b as a dict keyed like ``paper_a_metrics``."""
        skip = {"method", "operations", "iterations"}
        return {f.name: float(getattr(self, f.name)) for f in fields(self) if f.name not in skip}


#: Paper A Table 1 ("Comparison of feedforward control methods"), one column per method.
TABLE_1: Mapping[str, Table1Column] = MappingProxyType(
    {
        "ilc": Table1Column(
            method="ILC",
            peak_error_scan=1.83e-7,
            rms_error_scan=1.4e-9,
            settling_time=0.0,
            peak_error_acceleration=2.92e-7,
            mean_squared_sensitivity=1.88e-12,
            energy_beyond_bandwidth=3.89e4,
            energy_beyond_bandwidth_ff=1.03e4,
            peak_effort=2.51,
            peak_effort_ff=2.44,
            operations="2NL",
            iterations=9,
        ),
        "ift": Table1Column(
            method="IFT",
            peak_error_scan=5.25e-7,
            rms_error_scan=3.28e-9,
            settling_time=0.063,
            peak_error_acceleration=3.46e-6,
            mean_squared_sensitivity=8.78e-13,
            energy_beyond_bandwidth=4.32e4,
            energy_beyond_bandwidth_ff=6.36e2,
            peak_effort=2.47,
            peak_effort_ff=2.44,
            operations="(20N + 210)L",
            iterations=10,
        ),
        "adaptive": Table1Column(
            method="Adaptive",
            peak_error_scan=2.18e-7,
            rms_error_scan=1.18e-9,
            settling_time=0.056,
            peak_error_acceleration=1.12e-6,
            mean_squared_sensitivity=1.16e-12,
            energy_beyond_bandwidth=4.78e4,
            energy_beyond_bandwidth_ff=7.74e2,
            peak_effort=2.46,
            peak_effort_ff=2.47,
            operations="40N",
            iterations=1,
        ),
    }
)

#: Method keys of :data:`TABLE_1`, in the paper's column order.
METHODS: tuple[str, ...] = tuple(TABLE_1)


def operations_count(method: str, n_samples: int, n_iterations: int = 1) -> int:
    """Return paper A's operation count (Table 1, row 8) for ``N`` samples, ``L`` iterations.

    Parameters
    ----------
    method : {"ilc", "ift", "adaptive"}
        Table 1 column.
    n_samples : int
        ``N``, samples per trial, >= 1.
    n_iterations : int, optional
        ``L``, iterations, >= 1. The adaptive formula ``40N`` has no ``L`` (one run).

    Returns
    -------
    int
        Number of scalar additions and multiplications (Table 1 footnote).

    Notes
    -----
    Table 1, row 8: ILC :math:`2NL`, IFT :math:`(20N + 210)L`, Adaptive :math:`40N`. Per
    iteration (``L = 1``) ILC needs the fewest; in total ILC exceeds the adaptive method's
    ``40N`` once ``L > 20`` (the paper's ILC ran ``L = 9``).

    References
    ----------
    Paper A, Table 1, row 8 and its footnote.

    Examples
    --------
    >>> [operations_count(m, 1000, 9) for m in METHODS]
    [18000, 181890, 40000]
    """
    _checks.one_of("method", method, METHODS)
    n = _checks.positive_int("n_samples", n_samples)
    n_iter = _checks.positive_int("n_iterations", n_iterations)
    if method == "ilc":
        return 2 * n * n_iter
    if method == "ift":
        return (20 * n + 210) * n_iter
    return 40 * n


def table_1_values(
    n_samples: int | None = None, *, per_iteration: bool = True
) -> dict[str, dict[str, float]]:
    """Return Table 1 as ``{method: {key: value}}``, optionally with row 8 evaluated.

    Parameters
    ----------
    n_samples : int, optional
        ``N`` for row 8; if given, each method gets an ``"operations"`` entry.
    per_iteration : bool, optional
        Row 8 with ``L = 1`` (True, the paper's "per iteration" comparison) or with the
        iterations behind Table 1 (ILC 9, IFT 10, Adaptive 1 run).

    Returns
    -------
    dict
        ``{"ilc": {...}, "ift": {...}, "adaptive": {...}}`` of plain floats, the form
        :func:`claim_holds` takes.

    Examples
    --------
    >>> table_1_values()["ilc"]["peak_error_scan"]
    1.83e-07
    """
    out = {}
    for key, col in TABLE_1.items():
        values = col.metrics()
        if n_samples is not None:
            n_iter = 1 if per_iteration else col.iterations
            values["operations"] = float(operations_count(key, n_samples, n_iter))
        out[key] = values
    return out


@dataclass(frozen=True)
class Claim:
    """One conclusion of paper A, stated briefly, with what it says about which rows."""

    id: str = ""  # stable identifier
    statement: str = ""  # the claim in one short sentence, with its Table 1 rows
    source: str = ""  # where paper A makes it (section, paragraph, table row, figure)
    method: str = ""  # the method the claim is about (a key of TABLE_1)
    rows: tuple[str, ...] = ()  # Table 1 keys it concerns ("operations" for row 8)
    direction: str | None = None  # "lower" / "higher" than every `versus`; None: qualitative
    versus: tuple[str, ...] = ()  # methods compared against
    note: str = ""  # what Table 1 shows where the text and the table differ in detail


_CMP = "Comparison of feedforward control methods"

#: The conclusions of paper A's Comparison and Conclusion sections.
CLAIMS: tuple[Claim, ...] = (
    Claim(
        "ilc_best_peak_errors",
        "ILC has the best peak error in scan and acceleration (rows 1, 4).",
        f"{_CMP}, para. 2 ('best performance in terms of metrics 1, 4, 7b, and 8'); Conclusion",
        "ilc",
        ("peak_error_scan", "peak_error_acceleration"),
        "lower",
        ("ift", "adaptive"),
    ),
    Claim(
        "ilc_lowest_peak_effort_ff",
        "ILC has the lowest peak feedforward effort (row 7b).",
        f"{_CMP}, para. 2 ('metrics 1, 4, 7b, and 8')",
        "ilc",
        ("peak_effort_ff",),
        "lower",
        ("adaptive",),
        "Table 1 prints 2.44 V for both ILC and IFT (a tie), so only Adaptive is beaten.",
    ),
    Claim(
        "ilc_least_operations",
        "ILC needs the fewest operations per iteration (row 8).",
        f"{_CMP}, paras. 2-3 ('lowest computational complexity required per iteration'); "
        "Conclusion ('least computational complexity')",
        "ilc",
        ("operations",),
        "lower",
        ("ift", "adaptive"),
        "2NL < 40N only while L < 20; with the paper's L = 9 ILC also needs fewer in total.",
    ),
    Claim(
        "ilc_highest_ff_energy",
        "ILC's feedforward is the noisiest: highest energy beyond bandwidth (row 6b, Fig 8).",
        f"{_CMP}, para. 2; Conclusion ('produced a noisy control signal')",
        "ilc",
        ("energy_beyond_bandwidth_ff",),
        "higher",
        ("ift", "adaptive"),
        "Row 6a (overall effort) is lowest for ILC; the text does not discuss row 6a.",
    ),
    Claim(
        "ilc_highest_sensitivity",
        "ILC has the highest mean squared sensitivity (row 5).",
        f"{_CMP}, para. 2",
        "ilc",
        ("mean_squared_sensitivity",),
        "higher",
        ("ift", "adaptive"),
    ),
    Claim(
        "ilc_noisy_error",
        "ILC leaves a noisy error signal (Figs 6-7).",
        "Conclusion ('produced a noisy control signal and error')",
        "ilc",
    ),
    Claim(
        "ilc_no_structure_assumed",
        "ILC assumes no structure of the plant or the disturbances, so it applies widely.",
        f"{_CMP}, para. 3 (first sentences)",
        "ilc",
    ),
    Claim(
        "ilc_trajectory_specific",
        "ILC's feedforward signal is valid for one trajectory only.",
        f"{_CMP}, para. 3",
        "ilc",
    ),
    Claim(
        "ift_lowest_ff_energy",
        "IFT's feedforward is the smoothest: lowest energy beyond bandwidth (row 6b, Fig 8).",
        f"{_CMP}, para. 3; Conclusion ('smooth signal with low high-frequency component')",
        "ift",
        ("energy_beyond_bandwidth_ff",),
        "lower",
        ("ilc", "adaptive"),
    ),
    Claim(
        "ift_lowest_sensitivity",
        "IFT has the lowest mean squared sensitivity (row 5).",
        f"{_CMP}, para. 3 ('results in a low mean squared sensitivity value (row 5)')",
        "ift",
        ("mean_squared_sensitivity",),
        "lower",
        ("ilc", "adaptive"),
        "The text says 'low'; Table 1 shows it lowest of the three.",
    ),
    Claim(
        "ift_worst_errors",
        "IFT has the worst peak scan, peak acceleration and RMS scan errors (rows 1, 2, 4).",
        f"{_CMP}, para. 3 ('poorest ... (row 1,2,4)'); Conclusion",
        "ift",
        ("peak_error_scan", "rms_error_scan", "peak_error_acceleration"),
        "higher",
        ("ilc", "adaptive"),
    ),
    Claim(
        "ift_more_operations_than_ilc",
        "IFT needs more operations than ILC (row 8).",
        f"{_CMP}, para. 3 ('IFT has higher computation complexity than ILC')",
        "ift",
        ("operations",),
        "higher",
        ("ilc",),
    ),
    Claim(
        "ift_needs_structure",
        "IFT needs assumed plant and disturbance structures; modelling errors degrade it.",
        f"{_CMP}, para. 3",
        "ift",
    ),
    Claim(
        "ift_feedforward_reusable",
        "IFT's feedforward controller F(s) carries over to other trajectories "
        "(its ripple compensator signal does not).",
        f"{_CMP}, para. 3",
        "ift",
    ),
    Claim(
        "adaptive_best_rms_scan",
        "Adaptive feedforward has the lowest RMS error during the scan (row 2).",
        f"{_CMP}, para. 4 ('best reduction of RMS error during the scan phase (row 2)'); "
        "Conclusion",
        "adaptive",
        ("rms_error_scan",),
        "lower",
        ("ilc", "ift"),
    ),
    Claim(
        "adaptive_ff_energy_below_ilc",
        "Adaptive feedforward is less noisy than ILC's: lower energy beyond bandwidth (row 6b).",
        f"{_CMP}, para. 4 ('lower than ILC (row 6b)')",
        "adaptive",
        ("energy_beyond_bandwidth_ff",),
        "lower",
        ("ilc",),
    ),
    Claim(
        "adaptive_near_ilc_peak_error",
        "Adaptive feedforward reduces peak error almost as well as ILC (rows 1, 4).",
        f"Conclusion ('performed almost as well as ILC at reducing peak error'); {_CMP}, para. 4",
        "adaptive",
        ("peak_error_scan", "peak_error_acceleration"),
        None,
        ("ilc",),
        "Table 1: Adaptive is 1.19x ILC in row 1 but 3.8x in row 4; 'almost' fits row 1 only.",
    ),
    Claim(
        "adaptive_single_run",
        "Adaptive feedforward performs in one run, without the iterations of ILC (9) and IFT (10).",
        f"{_CMP}, paras. 1 and 4",
        "adaptive",
    ),
)


def claim_holds(claim: Claim, values: Mapping[str, Mapping[str, float]]) -> bool:
    """Return whether a rank claim holds on ``values``: strict on every row and rival.

    Parameters
    ----------
    claim : Claim
        A claim with ``direction`` "lower" or "higher" (qualitative claims raise).
    values : mapping
        ``{method: {key: value}}`` covering ``claim.method``, ``claim.versus`` and
        ``claim.rows``, e.g. :func:`table_1_values` or the computed metrics of each method.

    Returns
    -------
    bool
        True if ``values[claim.method][row]`` is strictly lower (higher) than
        ``values[m][row]`` for every row in ``claim.rows`` and every ``m`` in ``claim.versus``.

    Examples
    --------
    >>> claim = next(c for c in CLAIMS if c.id == "adaptive_best_rms_scan")
    >>> claim_holds(claim, table_1_values())
    True
    """
    if claim.direction not in ("lower", "higher"):
        raise ValueError(
            f"claim must have direction 'lower' or 'higher' to be checked, got "
            f"{claim.direction!r} for claim {claim.id!r} (a qualitative claim)"
        )
    own = values[claim.method]
    for row in claim.rows:
        for other in claim.versus:
            a, b = float(own[row]), float(values[other][row])
            if not (a < b if claim.direction == "lower" else a > b):
                return False
    return True
