"""The papers' conclusions as data: each claim, its words, its criterion and its verdict.

A :class:`Claim` holds what a paper concludes (quoted, with the section or figure), and a
criterion: a function of a chapter's results that measures the claim and returns
:class:`Evidence` (the measured numbers, the margin to the threshold, the outcome). Each
threshold is a :class:`Threshold`, a named constant with its reason. :meth:`Claim.judge` turns
the evidence into a :class:`Verdict`, the row the book shows.

The chapters register their claims in :data:`REGISTRY` (paper A's in
:mod:`wafer_lib.experiments.claims_a`, paper B's in :mod:`wafer_lib.experiments.claims_b`); a
notebook, a test or a sweep calls the same :func:`judge` on its own results, and
:func:`verdict_frame` makes the table.

>>> LIMIT = Threshold(0.5, "the 400 Hz step at least halved (paper B, Fig 10)")
>>> c = Claim(
...     id="demo.halved", paper="B", where="Sec. V-D, Fig 10",
...     quote="mainly contributes to the removal of the frequency contributions around 400 Hz",
...     criterion=lambda ratio: Evidence.at_most("ratio", ratio, LIMIT),
...     register=False)
>>> v = c.judge(0.3)
>>> v.outcome, v.measured, round(v.margin, 2)
('reproduced', {'ratio': 0.3}, 0.2)
>>> c.judge(0.9).outcome
'not reproduced'
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import pandas as pd

from wafer_lib.experiments.records import Record

__all__ = [
    "Outcome",
    "Threshold",
    "Evidence",
    "Claim",
    "Verdict",
    "REGISTRY",
    "claims",
    "judge",
    "verdict_frame",
    "tally",
]


class Outcome(enum.StrEnum):
    """How a claim fares in the reproduction."""

    REPRODUCED = "reproduced"
    PARTLY = "partly"
    NOT = "not reproduced"
    INDETERMINATE = "indeterminate"


@dataclass(frozen=True)
class Threshold:
    """A named limit of a criterion and why it is where it is."""

    value: float  # the limit, in the unit of the measured value
    why: str  # its reason (the paper's words, a noise level, a convention)

    def __post_init__(self) -> None:
        if not isinstance(self.value, int | float) or isinstance(self.value, bool):
            raise ValueError(f"value must be a number, got {self.value!r}")
        if not self.why:
            raise ValueError("a threshold needs its reason (why)")


@dataclass(frozen=True)
class Evidence:
    """What a criterion measured: its numbers, the outcome and the margin to the threshold.

    ``margin`` is signed: positive by how much the claim holds, negative by how much it
    misses, in the unit of the measured value (None where no single threshold applies).
    """

    outcome: Outcome
    measured: Mapping[str, float]  # the numbers the criterion looked at
    margin: float | None = None  # distance to the threshold, > 0 where the claim holds
    note: str = ""  # one sentence: how the numbers were read

    def __post_init__(self) -> None:
        if not isinstance(self.outcome, Outcome):
            raise ValueError(f"outcome must be an Outcome, got {self.outcome!r}")
        object.__setattr__(self, "measured", {k: float(v) for k, v in self.measured.items()})
        if self.margin is not None:
            object.__setattr__(self, "margin", float(self.margin))

    @classmethod
    def at_most(cls, name: str, value: float, limit: Threshold, note: str = "") -> Evidence:
        """Reproduced if ``value <= limit.value`` (indeterminate if value is not finite)."""
        return cls._compare(name, value, limit.value - value, note)

    @classmethod
    def at_least(cls, name: str, value: float, limit: Threshold, note: str = "") -> Evidence:
        """Reproduced if ``value >= limit.value`` (indeterminate if value is not finite)."""
        return cls._compare(name, value, value - limit.value, note)

    @classmethod
    def within(
        cls, name: str, value: float, low: Threshold, high: Threshold, note: str = ""
    ) -> Evidence:
        """Reproduced if ``low.value <= value <= high.value``; margin to the nearer end."""
        return cls._compare(name, value, min(value - low.value, high.value - value), note)

    @classmethod
    def _compare(cls, name: str, value: float, margin: float, note: str) -> Evidence:
        value = float(value)
        if not math.isfinite(value):
            return cls(Outcome.INDETERMINATE, {name: value}, None, note or "no finite value")
        outcome = Outcome.REPRODUCED if margin >= 0 else Outcome.NOT
        return cls(outcome, {name: value}, margin, note)


#: Every registered claim by id (paper A's and paper B's modules fill it on import).
REGISTRY: dict[str, Claim] = {}


@dataclass(frozen=True)
class Claim:
    """One conclusion of a paper and the criterion that measures it."""

    id: str  # stable identifier, e.g. "B.pump_400"
    paper: str  # "A" or "B"
    quote: str  # the paper's own words
    where: str  # section, paragraph, table row or figure of the quote
    criterion: Callable[[Any], Evidence] = field(repr=False)  # results -> Evidence
    thresholds: Mapping[str, Threshold] = field(default_factory=dict)  # named limits used
    summary: str = ""  # the claim in a few words, for tables
    register: bool = field(default=True, repr=False, compare=False)  # add to REGISTRY

    def __post_init__(self) -> None:
        if not self.id or not isinstance(self.id, str):
            raise ValueError(f"id must be a non-empty string, got {self.id!r}")
        if self.paper not in ("A", "B"):
            raise ValueError(f"paper must be 'A' or 'B', got {self.paper!r}")
        if not self.quote or not self.where:
            raise ValueError(f"claim {self.id}: quote and where are required")
        if not callable(self.criterion):
            raise ValueError(f"claim {self.id}: criterion must be callable")
        if self.register:
            if self.id in REGISTRY and REGISTRY[self.id] != self:
                raise ValueError(f"claim id {self.id!r} is registered twice")
            REGISTRY[self.id] = self

    def judge(self, results: Any) -> Verdict:
        """Measure the claim on ``results`` (the chapter's run) and return its verdict."""
        evidence = self.criterion(results)
        if not isinstance(evidence, Evidence):
            raise TypeError(f"claim {self.id}: criterion returned {evidence!r}, not Evidence")
        return Verdict(
            id=self.id,
            paper=self.paper,
            summary=self.summary or self.quote,
            quote=self.quote,
            where=self.where,
            outcome=evidence.outcome.value,
            measured=dict(evidence.measured),
            margin=evidence.margin,
            note=evidence.note,
        )


@dataclass(frozen=True)
class Verdict(Record):
    """A claim's verdict in one run: outcome, measured numbers and margin (storable)."""

    id: str
    paper: str
    summary: str
    quote: str
    where: str
    outcome: str  # an Outcome value
    measured: dict[str, float]
    margin: float | None = None
    note: str = ""

    @property
    def holds(self) -> bool:
        """True where the claim is reproduced."""
        return self.outcome == Outcome.REPRODUCED.value


def claims(paper: str | None = None, ids: Iterable[str] | None = None) -> list[Claim]:
    """The registered claims, of one paper or by id, in registration order."""
    _load_registries()
    chosen = list(REGISTRY.values())
    if paper is not None:
        chosen = [c for c in chosen if c.paper == paper]
    if ids is not None:
        ids = list(ids)
        missing = [i for i in ids if i not in REGISTRY]
        if missing:
            raise KeyError(f"no claim {missing[0]!r}; known: {', '.join(REGISTRY)}")
        chosen = [REGISTRY[i] for i in ids]
    return chosen


def judge(results: Any, paper: str | None = None, ids: Iterable[str] | None = None) -> list:
    """Every chosen claim judged on ``results``: a list of :class:`Verdict`."""
    return [c.judge(results) for c in claims(paper, ids)]


def tally(verdicts: Iterable[Verdict]) -> dict[str, int]:
    """How many verdicts have each outcome, ``{"reproduced": n, "partly": ..., ...}``."""
    out = {o.value: 0 for o in Outcome}
    for v in verdicts:
        out[v.outcome] += 1
    return out


def verdict_frame(verdicts: Iterable[Verdict]) -> pd.DataFrame:
    """The verdicts as a table: claim, where, outcome, measured numbers, margin, note."""
    rows = []
    for v in verdicts:
        measured = "; ".join(f"{k} = {_num(x)}" for k, x in v.measured.items())
        rows.append(
            {
                "claim": v.summary,
                "where": v.where,
                "verdict": v.outcome,
                "measured": measured,
                "margin": "-" if v.margin is None else _num(v.margin),
                "note": v.note,
            }
        )
    return pd.DataFrame(rows, columns=["claim", "where", "verdict", "measured", "margin", "note"])


def _num(x: float) -> str:
    if not math.isfinite(x):
        return str(x)
    return f"{x:.3g}"


def _load_registries() -> None:
    # The papers' claim modules register on import; import them when present.
    import importlib

    for name in ("wafer_lib.experiments.claims_a", "wafer_lib.experiments.claims_b"):
        try:
            importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name != name:
                raise
