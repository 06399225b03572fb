"""The benchmarks' quick mode: they run, and the fast paths agree with the baselines.

No timing is asserted here (timed tests fail on noisy machines); ``make bench`` measures.
"""

import json

from wafer_lib.experiments import benchmarks as bench


def test_quick_bench_runs_and_fast_paths_agree(tmp_path, capsys):
    out = tmp_path / "bench.json"
    assert bench.main(["--quick", "--output", str(out)]) == 0
    data = json.loads(out.read_text())
    for row in data["trial_rows"]:
        # wafer_lib's trial against python-control, a plain Python loop and a compiled loop
        assert set(row["agreement"]) == {"python", "floor", "control"}
        assert max(row["agreement"].values()) < 1e-9
    for row in data["ilc_rows"]:
        assert row["relative_difference"] < 1e-9  # Riccati vs dense lifted solution
    assert data["cpu_count"] >= 1
    assert "trial_speedup_vs_control_2000" in data
    # the constrained-IFT penalty gradient: vectorised == loops (asserted inside the bench)
    assert data["cift_rows"][0]["plain_s"] is not None
    assert "norm-optimal ILC update" in capsys.readouterr().out
