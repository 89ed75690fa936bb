"""The study scripts under scenarios/ run for a newcomer (their --quick settings) and what they
write is consistent: the benchmark's paths agree with the SciPy baseline, the accuracy study's
errors fall with resolution for every solver, the impact study's outcome does not depend on the
time step. Speed itself is never asserted (these machines are shared and noisy)."""
import json

import numpy as np


def test_benchmark_quick_writes_a_consistent_report(tmp_path, study):
    res = study("benchmark").main(["--quick", "--repeats", "1", "--out", str(tmp_path)])
    on_disk = json.loads((tmp_path / "benchmark.json").read_text())
    assert on_disk["plate"][0]["n"] == res["plate"][0]["n"] == 21
    for row in on_disk["plate"]:
        assert row["agreement_with_scipy"] < 1e-12          # same scheme, same numbers
        for key in ("taichi_fused_Mnups", "taichi_per_step_Mnups", "scipy_Mnups", "scipy_plain_Mnups"):
            assert np.isfinite(row[key]) and row[key] > 0
    imp = on_disk["impact"]
    assert imp["fused"]["broken_joints"] == imp["per_step"]["broken_joints"] > 0
    assert abs(imp["fused"]["ball_vz_end"] - imp["per_step"]["ball_vz_end"]) < 1e-9
    text = (tmp_path / "benchmark.md").read_text()
    assert "| 21 x 21 |" in text and "| 81 x 81 |" in text
    assert (tmp_path / "benchmark.png").stat().st_size > 10_000


def test_accuracy_vs_cost_quick_errors_fall_with_resolution(tmp_path, study):
    summary = study("accuracy_vs_cost").main(["--quick", "--out", str(tmp_path)])
    for prob in ("cantilever", "plate"):
        runs = summary["results"][prob]
        assert set(runs) == {"taichi_dem float64", "taichi_dem float32", "SciPy baseline float64"}
        for rows in runs.values():
            err = [r["max_error"] for r in rows]
            assert all(np.diff(err) < 0), err
        # float32 changes nothing visible at these errors; the baseline is the same scheme
        e64 = np.array([r["max_error"] for r in runs["taichi_dem float64"]])
        e32 = np.array([r["max_error"] for r in runs["taichi_dem float32"]])
        esp = np.array([r["max_error"] for r in runs["SciPy baseline float64"]])
        assert np.allclose(e32, e64, rtol=1e-3)
        assert np.allclose(esp, e64, rtol=1e-4)         # the same scheme, sampled at the same steps
    for name in ("accuracy_vs_cost.png", "convergence.png", "accuracy_vs_cost.json"):
        assert (tmp_path / name).exists()


def test_impact_convergence_quick_outcome_does_not_depend_on_the_time_step(tmp_path, study):
    res = study("impact_convergence").main(["--quick", "--out", str(tmp_path)])
    for v in (200.0, 400.0):
        rows = [r for r in res["time_step"] if r["speed"] == v]
        assert len({r["outcome"] for r in rows}) == 1
        assert len({r["broken_joints"] for r in rows}) == 1
        grid = [r for r in res["grid"] if r["speed"] == v]
        assert len({r["outcome"] for r in grid}) == 1     # robust across grids, too (21, 41)
    assert (tmp_path / "impact_convergence.png").stat().st_size > 10_000
