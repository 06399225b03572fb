"""Expectations: strict in the book's runs, reporting elsewhere."""

import pytest

from wafer_lib.notebook.expectations import Expectations


def test_strict_raises_with_the_message():
    expect = Expectations(strict=True)
    assert expect(True, "fine")
    with pytest.raises(AssertionError, match="^the bound must hold$"):
        expect(False, "the bound must hold")


def test_lenient_records_prints_and_reports(capsys):
    expect = Expectations(strict=False)
    assert expect(1 < 2, "a") and not expect(3 < 2, ("tuple", 1))
    expect.report()
    out = capsys.readouterr().out
    assert "[check not holding at these parameters] ('tuple', 1)" in out
    assert "1 of 2 checks did not hold" in out and expect.failures == ["('tuple', 1)"]


def test_report_is_silent_when_everything_held(capsys):
    expect = Expectations(strict=False)
    expect(True, "a")
    expect.report()
    assert capsys.readouterr().out == ""


def test_strict_must_be_a_bool():
    with pytest.raises(ValueError, match="strict must be True or False"):
        Expectations(strict=1)


def test_each_names_every_failing_check(capsys):
    strict = Expectations(strict=True)
    assert strict.each({"a": True, "b": 1})
    with pytest.raises(AssertionError, match="^b fails\nc fails$"):
        strict.each({"a": True, "b fails": False, "c fails": 0})
    lenient = Expectations(strict=False)
    assert not lenient.each({"a": True, "b fails": False})
    assert lenient.failures == ["b fails"] and lenient.checked == 2
    assert "[check not holding at these parameters] b fails" in capsys.readouterr().out


def test_each_rejects_an_empty_or_bad_mapping():
    for bad in ({}, [("a", True)]):
        with pytest.raises(ValueError, match="non-empty mapping"):
            Expectations(strict=True).each(bad)


def test_for_run_is_strict_at_the_books_parameters_or_in_a_book_build(monkeypatch):
    ns = {"seed": 0, "output_dir": "x", "scan_velocity": 0.1875}
    monkeypatch.delenv("WAFER_BOOK_RUN", raising=False)
    assert Expectations.for_run("stage_a", ns).strict
    assert not Expectations.for_run("stage_a", {**ns, "seed": 1}).strict
    monkeypatch.setenv("WAFER_BOOK_RUN", "1")
    assert Expectations.for_run("stage_a", {**ns, "seed": 1}).strict
    monkeypatch.setenv("WAFER_BOOK_RUN", "yes")
    with pytest.raises(ValueError, match="WAFER_BOOK_RUN must be 0 or 1"):
        Expectations.for_run("stage_a", ns)


def test_relax_unless_the_inputs_are_the_books(monkeypatch, capsys):
    monkeypatch.delenv("WAFER_BOOK_RUN", raising=False)
    expect = Expectations(strict=True)
    expect.relax_unless(True, "fine")
    assert expect.strict
    expect.relax_unless(False, "the ilc run is a re-run")
    assert not expect.strict and "the ilc run is a re-run" in capsys.readouterr().out
    monkeypatch.setenv("WAFER_BOOK_RUN", "1")
    book = Expectations(strict=True)
    book.relax_unless(False, "ignored in a book build")
    assert book.strict
