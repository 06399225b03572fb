"""Tests of wafer_lib.notebook.results: metrics.json and signals .npz."""

import json

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from wafer_lib.notebook.results import read_metrics, read_signals, write_metrics, write_signals


def test_metrics_round_trip_and_numpy_conversion(tmp_path):
    m = {
        "a": np.float64(1.5),
        "b": np.int64(3),
        "c": np.array([1.0, 2.0]),
        "d": {"x": True},
        "e": "text",
        "f": None,
    }
    write_metrics(tmp_path / "run", m)
    back = read_metrics(tmp_path / "run")
    assert back == {"a": 1.5, "b": 3, "c": [1.0, 2.0], "d": {"x": True}, "e": "text", "f": None}
    json.loads((tmp_path / "run" / "metrics.json").read_text())  # valid strict JSON


@pytest.mark.parametrize(
    "bad", [float("nan"), float("inf"), [1.0, float("nan")], {"inner": float("-inf")}]
)
def test_non_finite_metric_raises_naming_the_key(tmp_path, bad):
    with pytest.raises(ValueError, match="metric 'peak"):
        write_metrics(tmp_path, {"peak": bad})


def test_unsupported_type_raises(tmp_path):
    with pytest.raises(ValueError, match="type JSON cannot hold: object"):
        write_metrics(tmp_path, {"peak": object()})


def test_signals_round_trip(tmp_path):
    sig = {"t": np.arange(5) * 0.1, "phase": np.array(["rest", "scan"])}
    write_signals(tmp_path, "signals", sig)
    back = read_signals(tmp_path, "signals")
    assert_array_equal(back["t"], sig["t"])
    assert_array_equal(back["phase"], sig["phase"])
