"""Tests of the chapter framework: settings ranges, claims and verdicts, tables, the start call."""

from __future__ import annotations

from dataclasses import dataclass

import pandas as pd
import pytest

from wafer_lib.evaluation import tables
from wafer_lib.experiments import claims as C
from wafer_lib.experiments.settings import ParameterError, Settings, parameters_of, setting
from wafer_lib.notebook import chapter
from wafer_lib.notebook.expectations import Expectations


@dataclass(frozen=True)
class Demo(Settings):
    seed: int = setting(0, low=0, high=2**32 - 1, why="a NumPy seed")
    step: float = setting(0.5, low=0.0, high=1.0, low_open=True, why="gamma")
    rule: str = setting("paper", choices=("paper", "trust_region"))
    on: bool = setting(True)


@pytest.mark.parametrize(
    "bad",
    [
        {"seed": -1},
        {"seed": 2**32},
        {"seed": 1.5},
        {"seed": True},
        {"step": 0.0},
        {"step": 1.0000001},
        {"step": float("nan")},
        {"step": float("inf")},
        {"step": "0.5"},
        {"rule": "other"},
        {"rule": ""},
        {"on": 1},
    ],
)
def test_settings_refuse_every_bad_value_by_name(bad):
    (name,) = bad
    with pytest.raises(ParameterError, match=rf"^{name} must be"):
        Demo(**bad)


def test_settings_accept_the_ends_and_convert_ints():
    assert Demo(seed=0).seed == 0 and Demo(seed=2**32 - 1).seed == 2**32 - 1
    d = Demo(step=1)
    assert d.step == 1.0 and isinstance(d.step, float)
    assert Demo().replace(rule="trust_region").rule == "trust_region"
    with pytest.raises(ParameterError):
        Demo().replace(step=2.0)
    assert [p.name for p in parameters_of(Demo)] == ["seed", "step", "rule", "on"]
    assert Demo().as_dict() == {"seed": 0, "step": 0.5, "rule": "paper", "on": True}


def test_a_setting_whose_default_is_not_allowed_is_a_bug():
    with pytest.raises(ParameterError):

        @dataclass(frozen=True)
        class Bad(Settings):
            x: float = setting(2.0, low=0.0, high=1.0)

        parameters_of(Bad)


LIMIT = C.Threshold(1.0, "test limit")


def _claim(**kw):
    base = dict(
        id="T.demo",
        paper="A",
        quote="a quote",
        where="Table 1",
        criterion=lambda x: C.Evidence.at_most("x", x, LIMIT),
        register=False,
    )
    base.update(kw)
    return C.Claim(**base)


def test_evidence_outcomes_and_margins():
    assert _claim().judge(0.25).margin == 0.75
    v = _claim().judge(1.5)
    assert v.outcome == "not reproduced" and v.margin == -0.5 and not v.holds
    assert _claim().judge(float("nan")).outcome == "indeterminate"
    lo, hi = C.Threshold(2.0, "low end"), C.Threshold(5.0, "high end")
    e = C.Evidence.within("db", 3.0, lo, hi)
    assert e.outcome == C.Outcome.REPRODUCED and e.margin == 1.0
    assert C.Evidence.within("db", 5.5, lo, hi).margin == -0.5
    assert C.Evidence.at_least("db", 1.0, lo).outcome == C.Outcome.NOT


def test_claims_refuse_bad_definitions():
    with pytest.raises(ValueError, match="paper"):
        _claim(paper="C")
    with pytest.raises(ValueError, match="quote"):
        _claim(quote="")
    with pytest.raises(ValueError, match="reason"):
        C.Threshold(1.0, "")
    with pytest.raises(TypeError, match="not Evidence"):
        _claim(criterion=lambda x: True).judge(0)


def test_registry_refuses_a_second_claim_with_the_same_id():
    first = _claim(id="T.unique_once", register=True)
    try:
        with pytest.raises(ValueError, match="registered twice"):
            _claim(id="T.unique_once", quote="another", register=True)
        assert C.claims(ids=["T.unique_once"]) == [first]
        with pytest.raises(KeyError, match="no claim"):
            C.claims(ids=["T.nothing"])
    finally:
        C.REGISTRY.pop("T.unique_once")


def test_verdicts_round_trip_and_tabulate():
    v = _claim().judge(0.5)
    back = C.Verdict.from_json(v.to_json())
    assert back == v
    df = C.verdict_frame([v, _claim().judge(3.0)])
    assert list(df["verdict"]) == ["reproduced", "not reproduced"]
    assert list(df["margin"]) == ["0.5", "-2"]
    assert C.tally([v]) == {"reproduced": 1, "partly": 0, "not reproduced": 0, "indeterminate": 0}


def test_tables_format_every_column_and_refuse_unknown_ones():
    df = pd.DataFrame({tables.header("x", "m"): [1.0, None], "name": ["a", "b"]})
    assert tables.header("rho", None) == "rho"
    text = tables.markdown(df, {"x (m)": "{:.2e}"})
    assert "1.00e+00" in text and "| -  " in text.replace("-   ", "-  ")
    with pytest.raises(KeyError, match="lacks"):
        tables.markdown(df, {"y": "{:.1f}"})
    with pytest.raises(TypeError):
        tables.markdown([[1]])
    dup = pd.DataFrame([[1, 2]], columns=["a", "a"])
    with pytest.raises(ValueError, match="duplicate"):
        tables.markdown(dup)


def test_start_checks_the_parameters_and_returns_the_checks(monkeypatch):
    monkeypatch.delenv("WAFER_BOOK_RUN", raising=False)
    ns = {"seed": 0, "output_dir": "x", "scan_velocity": 0.1875}
    expect = chapter.start("stage_a", ns)
    assert isinstance(expect, Expectations) and expect.strict  # the book's own parameters
    assert not chapter.start("stage_a", {**ns, "seed": 3}).strict  # a reader's re-run
    with pytest.raises(ParameterError, match="scan_velocity"):
        chapter.start("stage_a", {**ns, "scan_velocity": 9.0})
    with pytest.raises(ValueError, match="glue keys"):
        chapter.glue_all({"": 1})


def test_a_notebook_with_a_settings_class_takes_its_parameters_from_it(monkeypatch):
    from wafer_lib.notebook import parameters as P

    extra = (P.Param("output_dir", str, None, why="a folder"),)
    monkeypatch.setitem(P.SETTINGS_CLASSES, "demo_nb", (__name__, "Demo", extra))
    assert [p.name for p in P.NOTEBOOK_PARAMETERS["demo_nb"]] == [
        "seed",
        "step",
        "rule",
        "on",
        "output_dir",
    ]
    assert "demo_nb" in list(P.NOTEBOOK_PARAMETERS)
    with pytest.raises(ParameterError, match=r"demo_nb: step must be .* \(gamma\), got 2"):
        P.check_namespace(
            "demo_nb", {"seed": 0, "step": 2, "rule": "paper", "on": True, "output_dir": "x"}
        )


def test_save_writes_the_run_and_its_provenance(tmp_path):
    import json

    v = _claim().judge(0.5)
    chapter.save(v, tmp_path / "out")
    assert (tmp_path / "out" / "verdict.json").is_file() and C.Verdict.load(tmp_path / "out") == v
    prov = json.loads((tmp_path / "out" / "provenance.json").read_text())
    assert "python" in json.dumps(prov).lower()
    with pytest.raises(TypeError, match="Record"):
        chapter.save({"a": 1}, tmp_path)
