"""Every study script's command-line entry (``main``) runs in its quick form, and what it writes
is consistent: the files are there, the JSON parses and says what made it (its "provenance": the
commit of this checkout, the package's and Taichi's versions, the date), and a few physical or
internal checks hold, each derived here (a closed form, an ordering, a quotient of numbers the
same JSON stores), never a number copied from an earlier run.

The mains of benchmark, accuracy_vs_cost, impact_convergence and sweep_benchmark are run by
tests/test_studies.py, material_cost's by tests/test_material_cost.py, render_paraview's (under
ParaView's pvbatch) by tests/test_render_paraview.py. Scripts left out here, and why, are listed
in ``NOT_RUN``."""
import datetime as dt
import json
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

from conftest import forge_a_block_digit

ROOT = Path(__file__).resolve().parents[1]

#: study scripts whose main no test runs, and why (tests/test_study_mains.py's docstring)
NOT_RUN = {
    "compile_benchmark": "measures cold compiles in fresh kernel caches (several minutes even --quick) and "
                         "writes into the repository's outputs/ (no --out)",
    "compile_options": "measures cold compiles with the offline cache off, six of them even --quick (minutes)",
}


#: study scripts whose main another test file runs (this module's docstring)
RUN_ELSEWHERE = {"benchmark": "test_studies.py", "accuracy_vs_cost": "test_studies.py",
                 "impact_convergence": "test_studies.py", "sweep_benchmark": "test_studies.py",
                 "material_cost": "test_material_cost.py", "render_paraview": "test_render_paraview.py"}


def test_every_study_main_is_run_by_a_test_or_says_why_not():
    """Each scenarios/*.py with a ``main`` is run here (a test that calls it by name), by the test
    file RUN_ELSEWHERE names, or listed in NOT_RUN with the reason."""
    import re

    mains = {p.stem for p in (ROOT / "scenarios").glob("*.py") if re.search(r"^def main\(", p.read_text(), re.M)}
    here = Path(__file__).read_text()
    run_here = {m for m in mains if re.search(rf"(run_main\(study, |study\()\"{m}\"", here)}
    for name, where in RUN_ELSEWHERE.items():
        text = (ROOT / "tests" / where).read_text()
        assert name in text, (name, where)     # (render_paraview's runs as a script, under pvbatch)
    assert not (set(NOT_RUN) & (run_here | set(RUN_ELSEWHERE))), "listed as not run, but run"
    assert mains == run_here | set(RUN_ELSEWHERE) | set(NOT_RUN), mains ^ (run_here | set(RUN_ELSEWHERE) | set(NOT_RUN))


# --------------------------------------------------------------------------------- provenance
def _git(*args, cwd=ROOT):
    return subprocess.run(["git", "-C", str(cwd), *args], capture_output=True, text=True, check=True).stdout.strip()


def expected_commit(root=ROOT):
    """HEAD of ``root``, with "-dirty" where a tracked file under taichi_dem/ or scenarios/ differs."""
    changed = [f for f in _git("diff", "--name-only", "HEAD", cwd=root).splitlines()   # staged or not
               if f.split("/")[0] in ("taichi_dem", "scenarios")]
    return _git("rev-parse", "HEAD", cwd=root) + ("-dirty" if changed else "")


def assert_provenance(data, since):
    """``data`` (a study's JSON) carries the provenance of a run made in this checkout after ``since``."""
    import taichi as ti

    import taichi_dem

    p = data["provenance"]
    assert set(p) == {"commit", "version", "taichi", "date"}, p
    assert p["commit"] == expected_commit()
    assert p["version"] == taichi_dem.__version__
    assert p["taichi"] == ".".join(map(str, ti.__version__))
    made = dt.datetime.fromisoformat(p["date"])
    assert made.tzinfo is not None and since - dt.timedelta(seconds=1) <= made <= _now() + dt.timedelta(seconds=1)


def _now():
    return dt.datetime.now(dt.timezone.utc)


def _load(path):
    assert path.is_file(), f"{path.name} was not written"
    return json.loads(path.read_text())


def _repo(tmp_path):
    """A small git repository with tracked files under taichi_dem/, scenarios/ and docs/."""
    repo = tmp_path / "repo"
    for rel in ("taichi_dem/a.py", "scenarios/s.py", "docs/d.md"):
        (repo / rel).parent.mkdir(parents=True, exist_ok=True)
        (repo / rel).write_text("x = 1\n")
    _git("init", "-q", cwd=repo)
    _git("add", ".", cwd=repo)
    _git("-c", "user.name=t", "-c", "user.email=t@example.org", "commit", "-qm", "one", cwd=repo)
    return repo


def test_source_commit_is_head_and_dirty_only_for_tracked_package_or_script_changes(tmp_path, monkeypatch):
    from taichi_dem.io.export import provenance, source_commit

    repo = _repo(tmp_path)
    head = _git("rev-parse", "HEAD", cwd=repo)
    assert len(head) == 40 and source_commit(repo) == head
    (repo / "taichi_dem" / "new.py").write_text("y = 2\n")          # untracked: not a change of the code
    (repo / "docs" / "d.md").write_text("changed\n")                # tracked, outside taichi_dem/ and scenarios/
    assert source_commit(repo) == head
    for rel in ("scenarios/s.py", "taichi_dem/a.py"):
        _git("checkout", "--", ".", cwd=repo)
        (repo / rel).write_text("x = 2\n")
        assert source_commit(repo) == head + "-dirty", rel
    # not the top of a work tree (an installed package's folder inside some repository), not a repository
    assert source_commit(repo / "taichi_dem") is None
    assert source_commit(tmp_path / "elsewhere") is None
    monkeypatch.setenv("PATH", str(tmp_path / "no-git-here"))       # git not installed
    assert source_commit(repo) is None
    assert provenance(repo)["commit"] is None


def test_provenance_of_this_checkout(tmp_path):
    from taichi_dem.io.export import provenance

    t0 = _now()
    assert_provenance({"provenance": provenance(ROOT)}, t0)
    assert provenance()["commit"] == provenance(ROOT)["commit"]   # the package's own repository by default


# ------------------------------------------------------------ the quick results, stored and compared
# Each deterministic quick main's JSON is also compared with the one stored in
# outputs/reference/quick/ (regression values: the quick run of the commit that stored them, whose
# consistency the checks of each test below confirmed), so a change that moves a study's numbers
# fails here the day it lands, in the slow set. Timings and the provenance are left out; numbers
# must agree to 1e-9 relative (1e-15 absolute: round-off readings such as a ledger's error), counts,
# outcomes and notes exactly. A change that moves them on purpose stores the new ones:
# TAICHI_DEM_WRITE_QUICK=1 python -m pytest -m slow tests/test_study_mains.py
QUICK = ROOT / "outputs" / "reference" / "quick"
UNTIMED = {"provenance", "seconds", "wall_time_s", "wall_s"}


def _untimed(d):
    if isinstance(d, dict):
        return {k: _untimed(v) for k, v in d.items() if k not in UNTIMED}
    if isinstance(d, list):
        return [_untimed(v) for v in d]
    return d


def _differences(got, want, where="", out=None):
    out = [] if out is None else out
    if isinstance(want, dict) and isinstance(got, dict):
        if set(got) != set(want):
            out.append(f"{where}: keys {sorted(set(got) ^ set(want))} differ")
        for k in set(got) & set(want):
            _differences(got[k], want[k], f"{where}.{k}", out)
    elif isinstance(want, list) and isinstance(got, list):
        if len(got) != len(want):
            out.append(f"{where}: {len(got)} items, stored {len(want)}")
        for k, (g, w) in enumerate(zip(got, want)):
            _differences(g, w, f"{where}[{k}]", out)
    elif isinstance(want, float) and isinstance(got, (int, float)) and not isinstance(got, bool):
        if not (got == want or abs(got - want) <= 1e-9 * max(abs(got), abs(want)) + 1e-15):
            out.append(f"{where}: {got!r}, stored {want!r}")
    elif got != want:
        out.append(f"{where}: {got!r}, stored {want!r}")
    return out


def assert_matches_stored(name, data):
    """``data`` (a quick main's JSON) equals outputs/reference/quick/<name>.json but for timings."""
    import os

    path = QUICK / f"{name}.json"
    got = json.loads(json.dumps(_untimed(data)))
    if os.environ.get("TAICHI_DEM_WRITE_QUICK") == "1":
        QUICK.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(got, sort_keys=True, separators=(",", ":")) + "\n")
        return
    assert path.is_file(), f"no stored quick result {path.relative_to(ROOT)}: store it with TAICHI_DEM_WRITE_QUICK=1"
    bad = _differences(got, json.loads(path.read_text()), name)
    assert not bad, "the quick study moved (store the new one with TAICHI_DEM_WRITE_QUICK=1 if meant):\n" + \
        "\n".join(bad[:20])


# --------------------------------------------------------------------------------- the mains
def run_main(study, script, args, out, json_name, stored=None):
    """scenarios/<script>.py's main(args + ["--out", out]): (the module, what main returned, the
    JSON it wrote), that JSON checked for this run's provenance and, with ``stored``, against the
    stored quick result of that name (:func:`assert_matches_stored`)."""
    mod = study(script)
    t0 = _now()
    returned = mod.main([*args, "--out", str(out)])
    res = _load(out / json_name)
    if stored is not None:
        assert_matches_stored(stored, res)
    assert_provenance(res, t0)
    return mod, returned, res


def test_section_loops_main(tmp_path, study):
    _, res, on_disk = run_main(study, "section_loops", [], tmp_path, "section_loops.json", stored="section_loops")
    assert (tmp_path / "section_loops.png").stat().st_size > 10_000
    assert on_disk["loops"] == res["loops"]
    L = on_disk["loops"]
    k, layered, iso = (np.array(L[key]) for key in ("kappa_over_k0", "layered_M_over_M0", "isotropic_M_over_M0"))
    first = np.arange(k.size) <= np.argmax(k >= 1.0)          # the first loading up to first yield: elastic
    assert np.allclose(layered[first], k[first], atol=1e-9) and np.allclose(iso[first], k[first], atol=1e-9)
    # a rectangle's fully plastic moment is 1.5 M0: no moment above it
    assert np.abs(layered).max() <= 1.5 + 1e-9 and np.abs(iso).max() <= 1.5 + 1e-9
    assert L["layered_plastic_work_J_per_m2"] > 0 and L["isotropic_plastic_work_J_per_m2"] > 0
    # (b) the fully plastic states lie on M/Mp + (N/Np)^2 = 1 (to the 16 fibres' resolution)
    pts = np.array(on_disk["interaction"]["fully_plastic"])
    assert np.allclose(pts[:, 1] + pts[:, 0] ** 2, 1.0, atol=1e-2)
    # (c) bending at a fixed membrane strain: elastic N/Np = the strain share at first, then it relaxes;
    # M stays under Mp and, unstretched, follows the closed form 1 - (k0/k)^2 / 3 of a rectangle
    for share, f in on_disk["interaction"]["fixed_strain"].items():
        m, n = np.array(f["M_over_Mp"]), np.array(f["N_over_Np"])
        assert n[0] == pytest.approx(float(share), abs=1e-9) and m.max() <= 1.0 + 1e-9
        if float(share) > 0:
            assert n[-1] < float(share) / 3
    f = on_disk["interaction"]["fixed_strain"]["0.0"]
    k_end = f["kappa_over_k0"][-1]
    assert f["M_over_Mp"][-1] == pytest.approx(1 - 1 / (3 * k_end ** 2), abs=1e-2)


def test_scipy_baseline_main(capsys, study):
    rows = study("scipy_baseline").main(["9", "15", "--steps", "300", "--repeats", "1"])
    out = capsys.readouterr().out
    assert [r["n"] for r in rows] == [9, 15]
    for r in rows:
        n = r["n"]
        assert r["steps"] == 300 and r["seconds"] > 0
        assert r["node_updates_per_s"] == pytest.approx(n * n * r["steps"] / r["seconds"], rel=1e-12)
        # simply supported: the edge nodes are held, the (n - 2)^2 inner ones are free
        assert r["free_node_updates_per_s"] == pytest.approx(r["node_updates_per_s"] * (n - 2) ** 2 / n ** 2, rel=1e-12)
        assert math.isfinite(r["w_centre"])
        assert f"{n:5d} x {n:<5d} {r['steps']:8d} steps" in out


def test_study_pages_main_checks_and_rewrites_the_blocks(tmp_path, monkeypatch, capsys, study):
    sp = study("study_pages")
    assert sp.main([]) == 0
    n = sum(len(sp.blocks(p)) for p in sp.pages())
    assert n > 0 and f"{n} of {n} data blocks agree with their JSON" in capsys.readouterr().out
    # --write, on a copy of a page with one digit of a block changed (the check's own failure is
    # tests/test_study_tables.py's): the block is its JSON's again, and only that block changed
    text, forged, _ = forge_a_block_digit(sp, tmp_path, monkeypatch)
    assert len(sp.stale()) == 1
    assert sp.main(["--write"]) == 0 and "1 data block(s) rewritten" in capsys.readouterr().out
    assert forged.read_text(encoding="utf-8") == text
    assert sp.main([]) == 0
    m = len(sp.blocks(forged))
    assert f"{m} of {m} data blocks agree with their JSON" in capsys.readouterr().out


def _bracket_ok(e, tol):
    """A bisection's result: lo < hi, at most 2 tol apart, v_bl their middle."""
    lo, hi = e["bracket"]
    assert lo < hi and hi - lo <= 2 * tol + 1e-9, e
    assert e["v_bl"] == pytest.approx(0.5 * (lo + hi), rel=1e-12), e


@pytest.mark.slow   # (about 20-30 s)
def test_fracture_rules_quick_main(tmp_path, study):
    fr, _, res = run_main(study, "fracture_rules", ["--quick"], tmp_path, "fracture_rules.json", stored="fracture_rules")
    assert (tmp_path / "fracture_rules.png").stat().st_size > 10_000
    tol = res["tol"]
    assert {(e["grid"], e["rule"]) for e in res["searches"]} == {(n, r) for n in (7, 9) for r in fr.RULES_OF["small"]}
    assert res["toughness_J_per_m2"]["small"] > 0
    for e in res["searches"]:
        _bracket_ok(e, tol)
        a = e["at_limit"]                      # the lowest perforating run is the bracket's top
        assert a["speed"] == pytest.approx(e["bracket"][1], rel=1e-12) and a["residual_speed"] > 0
        assert a["crack_length"] == pytest.approx(a["broken_joints"] * fr.TABLE1["size"] / (e["grid"] - 1), rel=1e-12)
        assert a["fracture_energy"] > 0 and a["plastic_work"] > 0
    lines = fr.table(res, "small")
    assert [ln.split(" |")[0] for ln in lines if ln.startswith("| 7 |") or ln.startswith("| 9 |")] == ["| 7", "| 9"]
    assert not any("not run" in ln or "search stopped" in ln for ln in lines)


@pytest.mark.slow   # (about 30-60 s: its own physics compiled)
def test_fracture_length_quick_main(tmp_path, study):
    fl, _, res = run_main(study, "fracture_length", ["--quick"], tmp_path, "fracture_length.json",
                          stored="fracture_length")
    assert (tmp_path / "fracture_length.png").stat().st_size > 10_000
    assert {(e["kinematics"], e["grid"]) for e in res["searches"]} == {("von_karman_resultant", n) for n in (9, 13)}
    for e in res["searches"]:
        _bracket_ok(e, res["tol"])
        a = e["at_limit"]                      # the lowest perforating run is the bracket's top
        assert a["speed"] == pytest.approx(e["bracket"][1], rel=1e-12) and a["residual_speed"] > 0
        assert a["fracture_energy"] > 0 and a["plastic_work"] > 0 and a["broken_joints"] > 0
        assert e["length"] == res["length_m"]
    lines = fl.table(res, "setup")
    assert "9, 13" in " ".join(lines)


def test_fracture_length_extrapolation_recovers_a_known_limit(study):
    """extrapolate(): three grids of v(h) = v0 + C h^p with the grids' own uneven ratios give back
    v0 and p; differences that change sign or grow give None."""
    fl = study("fracture_length")
    for p, c in ((2.0, 3e5), (1.3, -4e2), (0.7, 50.0)):
        three = [{"grid": n, "v_bl": 200.0 + c * fl.spacing(n) ** p} for n in (81, 121, 161)]
        ex = fl.extrapolate(three)
        assert ex["order"] == pytest.approx(p, rel=1e-6) and ex["v0"] == pytest.approx(200.0, abs=1e-6)
        assert ex["gci"] > 0
    assert fl.extrapolate([{"grid": n, "v_bl": v} for n, v in ((81, 200.0), (121, 205.0), (161, 203.0))]) is None
    assert fl.extrapolate([{"grid": n, "v_bl": v} for n, v in ((81, 200.0), (121, 201.0), (161, 203.0))]) is None


@pytest.mark.slow   # (about 30-60 s)
def test_fracture_length_cost_quick_main(tmp_path, study):
    fc, _, res = run_main(study, "fracture_length_cost", ["--quick"], tmp_path, "fracture_length_cost.json")
    assert {(r["kinematics"], r["grid"]) for r in res["rows"]} == {(k, 21) for k in fc.KINEMATICS_OF}
    for r in res["rows"]:
        assert r["rate_paper_Mnups"] > 0 and r["rate_length_Mnups"] > 0
        assert r["cost"] == pytest.approx(r["rate_paper_Mnups"] / r["rate_length_Mnups"], rel=1e-12)
    lines = fc.table(res)
    assert sum(ln.startswith("| small |") or ln.startswith("| von_karman_resultant |") for ln in lines) == len(res["rows"])


@pytest.mark.slow   # (13-35 s, the kernel cache warm or cold)
def test_stability_map_quick_main(tmp_path, study):
    sm, _, res = run_main(study, "stability_map", ["--quick"], tmp_path, "stability_map.json", stored="stability_map")
    assert (tmp_path / "stability_map.png").stat().st_size > 10_000
    # (a) stable below the critical step, diverged above it; energy never grows in a stable run
    for r in res["time_step"]:
        assert r["stable"] == (r["ratio"] < 1.0), r
        assert r["dt"] == pytest.approx(r["ratio"] * r["critical_dt"], rel=1e-9)
        if r["stable"]:
            assert r["growth"] <= 1.0 + 1e-9
    # (b) the discrete problem depends on h only through the time scale: one error for every thickness
    b = res["thinness"]
    assert all(r["stable"] for r in b) and len({round(r["h_over_dx"], 12) for r in b}) == len(b) > 1
    assert np.allclose([r["max_error"] for r in b], b[0]["max_error"], rtol=1e-6)
    assert np.allclose([r["dt_star"] for r in b], b[0]["dt_star"], rtol=1e-9)
    # (c) a stiffer contact lowers the automatic step, which stays under the critical one
    c = sorted(res["contact"], key=lambda r: r["factor"])
    assert all(r["stable"] and r["dt"] < r["critical_dt"] for r in c) and c[-1]["dt"] < c[0]["dt"]
    # (d) heavy fracture: the same plate at half the step, a tighter ledger
    d = sorted(res["fracture"], key=lambda r: -r["safety"])
    assert all(r["broken_joints"][-1] > 0 for r in d)
    assert d[1]["dt"] / d[0]["dt"] == pytest.approx(d[1]["safety"] / d[0]["safety"], rel=1e-9)
    assert d[1]["max_energy_error"] < d[0]["max_energy_error"]
    lines = sm.table(res)
    assert [ln[:5] for ln in lines if ln.startswith("| (")] == ["| (a)", "| (b)", "| (c)", "| (d)"]


@pytest.mark.slow   # (about 70 s: five variants compile)
def test_membrane_cost_main_on_a_small_grid(tmp_path, study):
    mc, _, res = run_main(study, "membrane_cost", ["--grids", "9"], tmp_path, "membrane_cost.json")
    (row,) = res["rows"]
    assert row["grid"] == 9 and set(row["mean"]) == set(mc.VARIANTS)
    for v, ns in row["ns_per_node_step"].items():
        assert len(ns) == mc.WINDOWS and all(x > 0 for x in ns)
        assert row["mean"][v] == pytest.approx(sum(ns) / len(ns), rel=1e-12)
    # membrane action adds joints: the critical (and default) step cannot grow
    for v, (kin, _) in mc.VARIANTS.items():
        if kin == "von_karman":
            assert row["dt_s"][v] <= row["dt_s"]["small"] * (1 + 1e-12), v
    lines = mc.table(res)
    assert sum(ln.startswith("| 9 x 9 |") for ln in lines) == 1


@pytest.mark.slow   # (10-40 s, the kernel cache warm or cold)
def test_large_deflection_study_quick_main(tmp_path, study):
    ld, summary, res = run_main(study, "large_deflection_study", ["--quick"], tmp_path, "large_deflection.json",
                                stored="large_deflection")
    for name in ("large_deflection.png", "ballistic_kinematics.png"):
        assert (tmp_path / name).stat().st_size > 10_000
    assert set(res["impact"]) == set(ld.KINEMATICS) and res["impact"]["small"]["dt"] == ld.DT[11]
    for kin, r in res["impact"].items():
        assert len(r["t_us"]) == len(r["centre_w_mm"]) == len(r["membrane_energy"])
        assert r["max_energy_error"] < 1e-2 and r["dt"] == res["impact"]["small"]["dt"]
    # membrane energy is stored only where there is membrane action
    assert max(res["impact"]["small"]["membrane_energy"]) == 0.0
    assert max(res["impact"]["von_karman"]["membrane_energy"]) > 0.0
    assert set(res["limits"]) == {f"{k}/{n}" for k in ld.KINEMATICS for n in (11, 15)}
    for e in res["limits"].values():
        _bracket_ok(e, 25.0)
    assert summary["limits"] == res["limits"]


@pytest.mark.slow   # (about 45 s: the four parts on 7 x 7 / 9 x 9 plates)
def test_ballistic_studies_quick_main(tmp_path, study):
    bs = study("ballistic_studies")
    t0 = _now()
    out = bs.main(["--quick", "--out", str(tmp_path)])
    assert set(out) == set(bs.PARTS)
    files = {name: _load(tmp_path / bs.DATA[name]) for name in bs.PARTS}
    for name, data in files.items():
        assert_matches_stored(f"ballistic_{name}", data)
    for name, res in files.items():
        assert_provenance(res, t0)
    for name in ("options", "grids", "readings"):
        assert (tmp_path / f"ballistic_{name}.png").stat().st_size > 10_000, name

    def v50_ok(e):
        if e.get("v50") is not None:
            assert e["ci95"][0] <= e["v50"] <= e["ci95"][1] and e["v10"] <= e["v50"] <= e["v90"]
            assert 0 <= e["perforated"] <= e["n"]

    opts = files["options"]["options"]
    assert set(opts) == {f"{m}/{law}" for m, law in bs.OPTIONS}
    for e in opts.values():
        _bracket_ok(e, e["tol"])
        v50_ok(e)
    for grid in files["grids"]["grids"].values():
        for e in grid["options"].values():
            _bracket_ok(e, grid["tol"])
            v50_ok(e)
    # a reading stopped at 200 m/s has its ballistic limit above 200 m/s, a perforating one below
    for r in files["readings"]["readings"]:
        lo, hi = r["bracket"]
        assert lo < hi
        if r["at_200"]["outcome"] == "stopped":
            assert hi > 200.0, r
        elif r["at_200"]["outcome"] == "perforation":
            assert lo < 200.0, r
    assert set(files["sources"]["sources"]) >= {"impact point only", "material only"}


#: the laws the quick material-laws main runs here: a perfectly plastic, a rate-law and a von Mises
#: plate with membrane action and the von Mises points of small mode (all eleven take 5 min cold)
QUICK_LAWS = ("table1", "table1_rate", "table1_nu033", "small_nu033")


@pytest.mark.slow   # (about 40 s warm, 2 min with a cold kernel cache: four laws on a 9 x 9 plate)
def test_material_laws_quick_main(tmp_path, study):
    ml, _, res = run_main(study, "material_laws", ["--quick", "--laws", *QUICK_LAWS], tmp_path, "material_laws.json",
                          stored="material_laws")
    assert (tmp_path / "material_laws.png").stat().st_size > 10_000
    assert res["tol"] == 25.0 and res["max_t_end"] == pytest.approx(10 * res["t_end"], rel=1e-12)
    assert res["laws"] == {k: repr(ml.material(k)) for k in ml.LAWS}
    assert sorted((e["grid"], e["law"]) for e in res["searches"]) == sorted((9, k) for k in QUICK_LAWS)
    for e in res["searches"]:
        if e["v_bl"] is None:                  # a search may stop (its note says why), never silently
            assert e["note"] and e["note"].startswith("search stopped"), e
            continue
        _bracket_ok(e, res["tol"])
        a = e["at_limit"]                      # the lowest perforating run is the bracket's top
        assert a["speed"] == pytest.approx(e["bracket"][1], rel=1e-12), e
        assert a["residual_speed"] > 0 and a["plastic_work"] > 0 and a["broken_joints"] > 0, e
    # the docs' tables render from it: a row per law, "not run" for the laws left out
    for which, laws in ml.TABLES.items():
        rows = {ln.split(" | ")[0][2:]: ln for ln in ml.table(res, which)[2:]}
        assert set(rows) == {ml.LABELS[k] for k in laws}, which
        for k in laws:
            assert ("not run" in rows[ml.LABELS[k]]) == (k not in QUICK_LAWS), (which, k)


@pytest.mark.slow   # (35-60 s, with the machine's load: 21 x 21, three variants, 1 and 64 cases, one repeat each)
def test_membrane_rate_quick_main(tmp_path, study):
    mr, _, res = run_main(study, "membrane_rate", ["--quick", "--repeats", "1", "--label", "test"], tmp_path,
                          "membrane_rate.json")
    assert res["label"] == "test" and res["machine"]["cpus"] >= 1
    assert [(r["grid"], r["cases"]) for r in res["rows"]] == [(21, 1), (21, 64)]
    for r in res["rows"]:
        n, cases = r["grid"], r["cases"]
        for v in mr.VARIANTS:
            t = r[v]
            # the rate is the node-updates of the timed steps over their wall time
            assert t["rate_Mnups"] == pytest.approx(cases * t["steps"] * n * n / t["wall_s"] / 1e6, rel=1e-12), v
            assert t["steps"] >= round(mr.WINDOW / t["dt_s"]) and cases * t["steps"] * n * n >= mr.MIN_UPDATES, v
            assert t["first_launch_s"] > 0 and t["dt_s"] > 0
        assert r["ratio"] == pytest.approx(r["von_karman"]["rate_Mnups"] / r["small"]["rate_Mnups"], rel=1e-12)
        assert r["ratio_resultant"] == pytest.approx(r["resultant"]["rate_Mnups"] / r["small"]["rate_Mnups"], rel=1e-12)
        # membrane action adds joints: its step cannot be longer than small mode's
        assert r["von_karman"]["dt_s"] <= r["small"]["dt_s"] * (1 + 1e-12)
        assert r["resultant"]["dt_s"] <= r["small"]["dt_s"] * (1 + 1e-12)
    lines = mr.table([res, res])               # the speed page's table renders it (here beside itself)
    assert [ln.split(" |")[0] for ln in lines[2:]] == ["| 21 x 21, one case", "| 21 x 21, 64 cases in one ensemble"]


# (1-2 s with the kernel cache warm: one option's bisection and nine scattered runs on a 7 x 7 plate)
def test_ballistic_study_quick_main(tmp_path, study, capsys):
    bs = study("ballistic_study")
    t0 = _now()
    summary = bs.main(["--quick", "--no-progress", "--out", str(tmp_path)])
    res = _load(tmp_path / "ballistic_limit.json")
    assert_matches_stored("ballistic_study", res)
    assert_provenance(res, t0)
    for name in ("runs.csv", "ballistic_limit.png", "test_report.txt"):
        assert (tmp_path / name).is_file(), name
    assert summary["out"] == str(tmp_path)
    assert json.loads(json.dumps({k: v for k, v in summary.items() if k != "out"})) == res
    # the quick configuration, and a later option overriding it
    assert (res["grid"], res["tol"], res["runs"], res["speeds"]) == (7, 25.0, 9, [50.0, 800.0])
    assert set(res["options"]) == {"joint/hertz"}
    e = res["options"]["joint/hertz"]
    _bracket_ok(e, res["tol"])
    if e.get("v50") is not None:
        assert e["ci95"][0] <= e["v50"] <= e["ci95"][1] and e["v10"] <= e["v50"] <= e["v90"]
    assert f"v_bl = {e['v_bl']:.1f} m/s" in capsys.readouterr().out
