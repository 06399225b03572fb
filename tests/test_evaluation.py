"""Tests of experiments.protocol: the common evaluation protocol of paper A's comparison."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from wafer_lib.evaluation.metrics import METRIC_KEYS
from wafer_lib.experiments.protocol import (
    evaluation_seeds,
    mean_metrics,
    nominal_bandwidth,
    trial_metrics,
)
from wafer_lib.machines.stage_a import StageA
from wafer_lib.models.nominal_a import NominalModelA, nominal_feedforward
from wafer_lib.models.trajectory import ScanProfile, scan_trajectory


def test_seeds_are_disjoint_from_learning_seeds_and_shared():
    a = evaluation_seeds(3, 4)
    assert a == evaluation_seeds(3, 4)
    assert len(set(a)) == 4 and min(a) >= 1_000_000
    assert not set(a) & set(evaluation_seeds(4, 4))


def test_mean_metrics_average_per_trial_values():
    traj = scan_trajectory(ScanProfile(scan_duration=0.1))
    machine = StageA()
    u = nominal_feedforward(NominalModelA(), traj)
    trials = [machine.run(traj, u, seed=s) for s in evaluation_seeds(0, 3)]
    wb = nominal_bandwidth()
    per = [trial_metrics(t, 0.1875, wb) for t in trials]
    mean = mean_metrics(trials, 0.1875, wb)
    for key in METRIC_KEYS:
        assert_allclose(mean[key], np.mean([p[key] for p in per]))
        assert_allclose(mean[f"{key}_std"], np.std([p[key] for p in per], ddof=1))
    assert mean["evaluation_trials"] == 3
    assert mean["rms_error_scan_std"] > 0  # the seeds differ


@pytest.mark.parametrize("seed", [-1, 1.5, True])
def test_bad_seed_raises(seed):
    with pytest.raises(ValueError, match="seed must be an integer >= 0"):
        evaluation_seeds(seed)


def test_bad_count_and_empty_trials_raise():
    with pytest.raises(ValueError, match="count must be an integer >= 1, got 0"):
        evaluation_seeds(0, 0)
    with pytest.raises(ValueError, match="at least one Trial"):
        mean_metrics([], 0.1875, 800.0)
