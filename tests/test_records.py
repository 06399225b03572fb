"""Tests of experiments.records: typed run results saved and loaded with one schema."""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from wafer_lib.experiments.records import INLINE_LIMIT, Record, RecordError


@dataclass(frozen=True)
class Inner(Record):
    label: str
    values: np.ndarray


@dataclass(frozen=True)
class Outer(Record):
    name: str
    count: int
    ratio: float
    flag: bool
    big: np.ndarray
    small: np.ndarray
    phases: np.ndarray
    pair: tuple[float, float]
    inner: Inner
    maybe: Inner | None = None
    by_name: dict[str, Inner] = field(default_factory=dict)
    history: tuple[Inner, ...] = ()
    notes: list[str] = field(default_factory=list)
    worst: float = float("inf")


def _outer() -> Outer:
    rng = np.random.default_rng(0)
    return Outer(
        name="ilc",
        count=3,
        ratio=0.1 + 0.2,  # not exactly 0.3: the round trip must keep every bit
        flag=True,
        big=rng.standard_normal((4, INLINE_LIMIT)),
        small=np.array([1, 2, 3], dtype=np.int64),
        phases=np.array(["rest", "scan"]),
        pair=(1.0, float("nan")),
        inner=Inner("a", np.arange(5.0)),
        maybe=Inner("b", np.zeros(INLINE_LIMIT + 1)),
        by_name={"x": Inner("x", np.ones(2))},
        history=(Inner("h0", np.ones(1)), Inner("h1", np.ones(200))),
        notes=["one", "two"],
        worst=-float("inf"),
    )


def _same(a: Outer, b: Outer) -> None:
    assert (a.name, a.count, a.flag, a.notes) == (b.name, b.count, b.flag, b.notes)
    assert a.ratio == b.ratio and a.worst == b.worst
    assert_array_equal(a.big, b.big)
    assert a.small.dtype == b.small.dtype and a.phases.dtype.kind == b.phases.dtype.kind == "U"
    assert_array_equal(a.phases, b.phases)
    assert a.pair[0] == b.pair[0] and np.isnan(b.pair[1])
    assert isinstance(b.inner, Inner) and isinstance(b.maybe, Inner)
    assert_array_equal(a.maybe.values, b.maybe.values)
    assert isinstance(b.by_name["x"], Inner) and [h.label for h in b.history] == ["h0", "h1"]
    assert_array_equal(a.history[1].values, b.history[1].values)


def test_json_round_trip_keeps_every_value():
    run = _outer()
    _same(run, Outer.from_json(run.to_json()))


def test_folder_round_trip_puts_large_arrays_in_npz(tmp_path):
    run = _outer()
    path = run.save(tmp_path)
    assert path.name == "outer.json" and (tmp_path / "outer.npz").exists()
    data = json.loads(path.read_text())
    assert data["big"] == {"__npz__": "big"}  # not inline
    assert "__array__" in data["small"]
    _same(run, Outer.load(tmp_path))


def test_file_name_is_snake_case():
    assert Outer.file_name() == "outer"

    @dataclass(frozen=True)
    class IlcRun(Record):
        x: int = 0

    assert IlcRun.file_name() == "ilc_run"

    @dataclass(frozen=True)
    class StageARun(Record):
        x: int = 0

    @dataclass(frozen=True)
    class FRFRun(Record):
        x: int = 0

    assert StageARun.file_name() == "stage_a_run" and FRFRun.file_name() == "frf_run"


def test_missing_corrupt_and_foreign_files_are_named(tmp_path):
    with pytest.raises(RecordError, match=r"outer\.json: no such file"):
        Outer.load(tmp_path)
    path = _outer().save(tmp_path)
    text = path.read_text()
    path.write_text(text[: len(text) // 2])  # truncated by a killed writer
    with pytest.raises(RecordError, match=r"outer\.json: corrupt or truncated JSON"):
        Outer.load(tmp_path)
    Inner("i", np.ones(2)).save(tmp_path, "outer")
    with pytest.raises(RecordError, match="holds a Inner, not a Outer"):
        Outer.load(tmp_path)
    data = json.loads(_outer().to_json())
    del data["count"]
    with pytest.raises(RecordError, match="field 'count' of Outer is missing"):
        Outer.from_json(json.dumps(data))
    data = json.loads(_outer().to_json())
    data["__schema__"] = 99
    with pytest.raises(RecordError, match="schema 99"):
        Outer.from_json(json.dumps(data))


def test_corrupt_npz_is_named(tmp_path):
    _outer().save(tmp_path)
    (tmp_path / "outer.npz").write_bytes(b"not a zip")
    with pytest.raises(RecordError, match=r"outer\.npz: corrupt array file"):
        Outer.load(tmp_path)


def test_a_failed_save_keeps_the_previous_record(tmp_path):
    good = _outer()
    good.save(tmp_path)

    @dataclass(frozen=True)
    class Bad(Record):
        thing: object

    with pytest.raises(RecordError, match="cannot store a set"):
        Bad({1}).save(tmp_path, "outer")
    _same(good, Outer.load(tmp_path))
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_refuses_what_it_cannot_store():
    @dataclass(frozen=True)
    class Bad(Record):
        thing: object

    with pytest.raises(RecordError, match="object arrays"):
        Bad(np.array([None, 1], dtype=object)).to_json()
    with pytest.raises(RecordError, match="dict keys must be strings"):
        Bad({1: 2}).to_json()


@dataclass(frozen=True)
class Plain:  # not a Record: a method's own parameters, say
    gain: float
    bounds: tuple[float, ...]


@dataclass(frozen=True)
class WithPlain(Record):
    params: Plain
    maybe: Plain | None = None


def test_plain_dataclasses_nest_by_their_field_type(tmp_path):
    run = WithPlain(Plain(2.0, (1.0, 2.0)), Plain(3.0, ()))
    back = WithPlain.from_json(run.to_json())
    assert back == run and isinstance(back.params.bounds, tuple)
    data = json.loads(run.to_json())
    data["params"]["__dataclass__"] = "Other"
    with pytest.raises(RecordError, match="a stored Other"):
        WithPlain.from_json(json.dumps(data))


@pytest.mark.parametrize("token", ["NaN", "Infinity", "-Infinity"])
def test_bare_non_finite_tokens_are_refused_naming_file_field_and_token(tmp_path, token):
    # json.loads accepts these non-standard tokens; a record never writes them (it writes
    # {"__float__": "nan"}), so a hand-edited or foreign file is refused, not read as NaN.
    path = _outer().save(tmp_path)
    data = json.loads(path.read_text())
    data["ratio"] = "BARE"
    path.write_text(json.dumps(data).replace('"BARE"', token))
    with pytest.raises(
        RecordError, match=rf"outer\.json: field ratio holds the bare JSON token {token},"
    ):
        Outer.load(tmp_path)


def test_bare_tokens_are_named_by_their_field_path():
    def with_bare(edit) -> str:
        data = json.loads(_outer().to_json())
        edit(data)
        return json.dumps(data).replace('"BARE"', "NaN")

    cases = {
        "pair.1": lambda d: d["pair"]["__tuple__"].__setitem__(1, "BARE"),
        "inner.values.2": lambda d: d["inner"]["values"]["__array__"].__setitem__(2, "BARE"),
        "by_name.x.label": lambda d: d["by_name"]["__dict__"]["x"].__setitem__("label", "BARE"),
        "notes.0": lambda d: d["notes"].__setitem__(0, "BARE"),
    }
    for field_path, edit in cases.items():
        with pytest.raises(RecordError, match=rf"^run\.json: field {field_path} holds the bare"):
            Outer.from_json(with_bare(edit), source="run.json")
    plain = json.loads(WithPlain(Plain(2.0, (1.0,))).to_json())
    plain["params"]["fields"]["gain"] = "BARE"
    with pytest.raises(RecordError, match="field params.gain holds the bare JSON token NaN"):
        WithPlain.from_json(json.dumps(plain).replace('"BARE"', "NaN"))


def test_explicit_non_finite_floats_still_load_and_others_are_refused(tmp_path):
    # The edge that stays legal: every non-finite float the writer makes.
    run = WithPlain(Plain(float("nan"), (float("inf"), -float("inf"))))
    back = WithPlain.from_json(run.to_json())
    assert np.isnan(back.params.gain) and back.params.bounds == (float("inf"), -float("inf"))
    data = json.loads(run.to_json())
    data["params"]["fields"]["gain"] = {"__float__": "1.5"}  # not what the writer makes
    with pytest.raises(RecordError, match=r"'1\.5'\}.* is not one of the non-finite floats"):
        WithPlain.from_json(json.dumps(data))


def test_a_missing_field_names_the_file_the_class_and_what_to_do(tmp_path):
    path = _outer().save(tmp_path)
    data = json.loads(path.read_text())
    del data["inner"]["label"]
    path.write_text(json.dumps(data))
    with pytest.raises(
        RecordError,
        match=r"outer\.json: inner: field 'label' of Inner is missing \(the file is older than "
        r"this Inner, or was edited by hand: run again the chapter that saves it\)",
    ):
        Outer.load(tmp_path)
