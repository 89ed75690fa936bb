"""How fast the von Karman impact runs next to the paper's small-deflection impact, in ONE process.

    python scenarios/membrane_rate.py             # 21 x 21 (1 and 64 cases), 81 x 81, 161 x 161 (~10 min)
    python scenarios/membrane_rate.py --quick     # 21 x 21 only (~3 min with a cold kernel cache)
    python scenarios/membrane_rate.py --reference # write the docs' numbers (outputs/reference/)
    python scenarios/membrane_rate.py --sections --reference   # the section models side by side

The scene is the paper's Table 1 impact (plasticity, fracture, Hertz contact) at 250 m/s, the ball
going through, in small mode and with membrane action (``kinematics="von_karman"``, in-plane
motion) in both its section models: the layered sections (the default) and the resultant links
(``section="resultant"``: the paper's joints beside axial links that yield in N), each at its own
default time step. The rate counts node-updates per
second (the n x n nodes times the steps, times the cases of an ensemble) over the first 60 us
after the first steps (which compile or load the kernels), so each grid times the same physics:
contact, the plastic zone spreading, the first cracks; where 60 us is fewer than 10 million
node-updates (21 x 21: 100 steps) the run goes on to that many (one case on 21 x 21: 13-17 ms,
the ball through and the plate ringing), since a shorter run times the launch. Each rate is the best of ``--repeats``
fresh ensembles (these VMs drift by up to 2x). The two kinds of physics are separate compiled
programs; their first launch (compile or cache load) is reported apart.

Writes ``membrane_rate.json`` to ``--out`` (default ``outputs/membrane_rate/``): per grid and
ensemble size the rates of both kinematics and their ratio, the steps timed, the step sizes.

    python scenarios/membrane_rate.py --before ../old-checkout --rounds 3

times another checkout's taichi_dem (with this script) beside this one's: for each grid, a fresh process of each in turn, ``--rounds`` times, each rate the best
of its rounds, so that the VM's drift falls on both alike; writes ``membrane_rate.json`` (this
code) and ``membrane_rate_before.json`` (the other).
"""
import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# (--before: the other checkout's code is timed by this script, in a process of its own)
sys.path.insert(0, os.environ.get("MEMBRANE_RATE_CODE", str(ROOT)))

WINDOW = 60e-6     # the physical time timed [s]
SPEED = 250.0      # the ball's speed [m/s]
MIN_UPDATES = 10_000_000   # at least these many node-updates per timing (a short run times its launch)


VARIANTS = {"small": dict(kinematics="small"), "von_karman": dict(kinematics="von_karman"),
            "resultant": dict(kinematics="von_karman", section="resultant")}
#: --sections: the von Karman impact with each section model of its links beside the small mode
SECTIONS = {"small": dict(kinematics="small"), "von_karman": dict(kinematics="von_karman"),
            "stress_resultant": dict(kinematics="von_karman", section="stress_resultant"),
            "resultant": dict(kinematics="von_karman", section="resultant")}


def rate(n: int, cases: int, variant: str, repeats: int, variants=None) -> dict:
    import taichi_dem as td
    from taichi_dem.studies.scenes.ball_impact import table1_case

    best, first = None, None
    for _ in range(repeats):
        ens = td.Ensemble([table1_case(SPEED + 0.01 * k, shape=(n, n), dt=None, **(variants or VARIANTS)[variant])
                           for k in range(cases)])
        dt = float(ens.dt[0])
        t0 = time.perf_counter()
        ens.run(3 * dt, samples=1)
        if first is None:
            first = time.perf_counter() - t0
        steps = max(int(round(WINDOW / dt)), -(-MIN_UPDATES // (cases * n * n)))
        t0 = time.perf_counter()
        ens.run(3 * dt + steps * dt, samples=2)
        wall = time.perf_counter() - t0
        ens.close()
        best = wall if best is None else min(best, wall)
    return {"rate_Mnups": cases * steps * n * n / best / 1e6, "wall_s": best, "steps": steps, "dt_s": dt,
            "first_launch_s": first}


#: the speed page's block (docs/speed.md): this code's run beside the code before it, timed in
#: turns (--before), both kept in outputs/reference/ (scenarios/study_pages.py)
DATA = {"rate": ("membrane_rate.json", "membrane_rate_before.json"),
        # the page's readings in words of the same two runs (tests/test_page_numbers.py)
        "findings": ("membrane_rate.json", "membrane_rate_before.json"),
        # --sections: the section models side by side, one process
        "sections": "membrane_rate_sections.json"}

#: the resultant links' ratio of the code before in an earlier run (the JSON of that run is not
#: kept): the speed page compares its day-to-day spread with this run's (a labelled note)
EARLIER_BEFORE_RATIOS = (0.59, 0.58, 0.48, 0.42)


def _where(r) -> str:
    """A row of the run in words: "on 21 x 21 (one case)", "with 64 cases in one ensemble", "on 81 x 81"."""
    if r["cases"] > 1:
        return f"with {r['cases']} cases in one ensemble"
    return f"on {r['grid']} x {r['grid']}" + (" (one case)" if r["grid"] == 21 else "")


def _row_name(r) -> str:
    return f"the {r['cases']}-case row" if r["cases"] > 1 else f"the {r['grid']} x {r['grid']} row"


def findings(res) -> list:
    """The speed page's readings in words of the stepping-rate run and the code before it: the VM's
    noise (the small mode is the same code in both), the ratios of the two section models to the
    small mode, and the half-rate target; raises where the data no longer bear the words out."""
    after, before = res
    old = {(r["grid"], r["cases"]): r for r in before["rows"]}
    noise = {(r["grid"], r["cases"]): abs(r["small"]["rate_Mnups"] / old[(r["grid"], r["cases"])]["small"]["rate_Mnups"] - 1)
             for r in after["rows"]}
    worst = max(noise, key=noise.get)
    layered = [r["ratio"] for r in after["rows"]]
    if not (1 / 6 < min(layered) and max(layered) < 0.27):
        raise ValueError(f"the layered sections' ratios {layered} are no longer 'a fifth to a quarter'")
    res_ratio = [r["ratio_resultant"] for r in after["rows"]]
    if not all(abs(x - 0.5) < 0.08 for x in res_ratio):
        raise ValueError(f"the resultant links' ratios {res_ratio} are no longer 'about half'")
    missed = [r for r in after["rows"] if r["ratio_resultant"] < 0.5]
    if len(missed) != 1 or missed[0]["ratio_resultant"] < 0.49:
        raise ValueError("the half-rate target is no longer missed 'by a hair' on exactly one row")
    before_ratios = [old[(r["grid"], r["cases"])]["ratio_resultant"] for r in after["rows"]]
    moved = max(abs(a - b) for a, b in zip(EARLIER_BEFORE_RATIOS, before_ratios))
    return [f"The small mode's code is the same in both, so its difference between the two columns is the "
            f"VM's noise: up to {100 * noise[worst]:.0f} % here ({_row_name(next(r for r in after['rows'] if (r['grid'], r['cases']) == worst))}: "
            "the code before fell in a slow period of the VM, its small mode too), and the ratios "
            f"themselves move by up to {moved:.2f} from one day to the next on this shared machine (the code before "
            f"this one gave {' / '.join(f'{x:.2f}' for x in EARLIER_BEFORE_RATIOS)} in an earlier run, a note of that "
            f"run, and {' / '.join(f'{x:.2f}' for x in before_ratios)} in this one). With the layered sections (the "
            "default) the von Karman impact runs at a fifth to a quarter of the small mode's rate; with the "
            "resultant links (`section=\"resultant\"`: the paper's joints beside axial links that yield in N, no "
            "section points; see the model) at about half of it on every grid of this run: "
            + ", ".join(f"{r['ratio_resultant']:.3f} {_where(r)}" for r in after["rows"][:-1])
            + f" and {after['rows'][-1]['ratio_resultant']:.3f} {_where(after['rows'][-1])}. The target, half the "
            f"small mode's rate, is reached to within the VM's noise and no more: {_where(missed[0])} it is missed "
            "by a hair, and another day's noise can put any grid a few hundredths either side of it."]


def _rate(x: float) -> str:
    """A rate [M node-updates/s] to 3 significant digits (105, 38.8, 9.57)."""
    return f"{x:.0f}" if x >= 99.95 else f"{x:#.3g}"


def sections_table(res) -> list:
    """The speed page's table of the section models (--sections): M node-updates/s per grid and
    the ratio of each von Karman section's rate to the small mode's, in one process."""
    rows = ["| grid | small | layered | ratio | stress resultant | ratio | resultant links | ratio |",
            "|---|---:|---:|---:|---:|---:|---:|---:|"]
    for r in res["rows"]:
        what = f"{r['grid']} x {r['grid']}" + (", one case" if r["cases"] == 1 else f", {r['cases']} cases in one ensemble")
        cells = [_rate(r["small"]["rate_Mnups"])]
        for v in ("von_karman", "stress_resultant", "resultant"):
            cells += [_rate(r[v]["rate_Mnups"]), f"{r[v]['rate_Mnups'] / r['small']['rate_Mnups']:.2f}"]
        rows.append(f"| {what} | " + " | ".join(cells) + " |")
    over = [r["stress_resultant"]["rate_Mnups"] / r["von_karman"]["rate_Mnups"] for r in res["rows"]]
    small = [r["small"]["rate_Mnups"] for r in res["rows"]]
    rows += ["", f"*Each rate the best of {res['rows'][0].get('rounds', 1)} rounds, the models in turns, one process.* "
             f"The stress-resultant points step at {min(over):.2f}-{max(over):.2f} times the layered sections' rate "
             f"across the rows, and neither reaches half the small mode's rate: the time of both is mostly in "
             f"the section points themselves (four per node, their stored resultants and flags, the joints "
             f"gathered from them in a second pass; the elastic, breakable plate's points of the table above), "
             f"which the two laws share. The small mode's own rate ranges {min(small):.0f}-{max(small):.0f} M "
             f"node-updates/s over the rows: the VM's drift, which the models' ratios to it carry too."]
    return rows


def table(res, which="rate") -> list:
    """The speed page's table, M node-updates/s per grid and kinematics, from the JSON of this run
    and of the run before (``res`` = the two, as DATA names them); which="findings": its readings
    in words; which="sections": the section models' table (:func:`sections_table`)."""
    if which == "findings":
        return findings(res)
    if which == "sections":
        return sections_table(res)
    after, before = res
    old = {(r["grid"], r["cases"]): r for r in before["rows"]}
    rows = ["| grid | small | von Karman, layered | ratio | von Karman, resultant | ratio | before: small | "
            "before: resultant | before: ratio |",
            "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in after["rows"]:
        what = f"{r['grid']} x {r['grid']}" + ("" if r["cases"] == 1 and r["grid"] > 21 else
                                              ", one case" if r["cases"] == 1 else
                                              f", {r['cases']} cases in one ensemble")
        b = old.get((r["grid"], r["cases"]))
        cells = [_rate(r['small']['rate_Mnups']), _rate(r['von_karman']['rate_Mnups']), f"{r['ratio']:.2f}",
                 _rate(r['resultant']['rate_Mnups']), f"{r['ratio_resultant']:.2f}"]
        cells += ([_rate(b['small']['rate_Mnups']), _rate(b['resultant']['rate_Mnups']),
                   f"{b['ratio_resultant']:.2f}"] if b else ["-", "-", "-"])
        rows.append(f"| {what} | " + " | ".join(cells) + " |")
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="21 x 21 only")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--out", default=str(ROOT / "outputs" / "membrane_rate"))
    ap.add_argument("--reference", action="store_true", help="write into outputs/reference/ (the docs' numbers)")
    ap.add_argument("--label", default="", help="a name for this run, kept in the JSON (e.g. the commit)")
    ap.add_argument("--before", default=None, help="another checkout to time beside this one, in turns")
    ap.add_argument("--rounds", type=int, default=3, help="with --before: turns of each checkout per grid")
    ap.add_argument("--label-before", default="before", help="with --before: the other checkout's label")
    ap.add_argument("--sections", action="store_true",
                    help="time each section model of the von Karman links (layered, stress_resultant, resultant) "
                         "beside the small mode, in turns (--rounds); writes membrane_rate_sections.json")
    ap.add_argument("--one", nargs=2, type=int, default=None, metavar=("N", "CASES"), help=argparse.SUPPRESS)
    ap.add_argument("--json", default=None, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.reference:
        a.out = str(ROOT / "outputs" / "reference")
    runs = [(21, 1), (21, 64)] + ([] if a.quick else [(81, 1), (161, 1)])
    if a.one:   # one grid, one process (the --before turns)
        import taichi_dem as td

        td.init("cpu")
        Path(a.json).write_text(json.dumps(_row(*a.one, a.repeats)))
        return
    if a.sections:
        import taichi_dem as td

        td.init("cpu")
        rows = []
        for n, cases in runs:
            # the variants in turns, --rounds times, each rate the best of its rounds: the VM's
            # drift (up to 2x over minutes) falls on all of them alike
            row = {"grid": n, "cases": cases, "rounds": a.rounds}
            for _ in range(a.rounds):
                for variant in SECTIONS:
                    got = rate(n, cases, variant, 1, SECTIONS)
                    if variant not in row or got["rate_Mnups"] > row[variant]["rate_Mnups"]:
                        row[variant] = got
            rows.append(row)
            print(f"{n:4d} x {n:<4d} {cases:3d} case(s): " + ", ".join(
                f"{v} {row[v]['rate_Mnups']:.2f} ({row[v]['rate_Mnups'] / row['small']['rate_Mnups']:.2f})"
                for v in SECTIONS), flush=True)
        _write(Path(a.out) / "membrane_rate_sections.json", a.label, rows)
        return
    if a.before:
        rows, before = _in_turns(a, runs)
        _write(Path(a.out) / "membrane_rate_before.json", a.label_before, before)
    else:
        import taichi_dem as td

        td.init("cpu")
        rows = []
        for n, cases in runs:
            rows.append(_row(n, cases, a.repeats))
            _say(rows[-1])
    _write(Path(a.out) / "membrane_rate.json", a.label, rows)


def _row(n: int, cases: int, repeats: int) -> dict:
    reps = repeats if n * n * cases <= 81 * 81 else 1
    row = {"grid": n, "cases": cases}
    for variant in VARIANTS:
        row[variant] = rate(n, cases, variant, reps)
    return _ratios(row)


def _ratios(row: dict) -> dict:
    row["ratio"] = row["von_karman"]["rate_Mnups"] / row["small"]["rate_Mnups"]
    row["ratio_resultant"] = row["resultant"]["rate_Mnups"] / row["small"]["rate_Mnups"]
    return row


def _say(row: dict, who: str = "") -> None:
    print(f"{who}{row['grid']:4d} x {row['grid']:<4d} {row['cases']:3d} case(s): small {row['small']['rate_Mnups']:6.2f}, "
          f"von Karman layered {row['von_karman']['rate_Mnups']:6.2f} (ratio {row['ratio']:.3f}), resultant "
          f"{row['resultant']['rate_Mnups']:6.2f} M node-updates/s (ratio {row['ratio_resultant']:.3f})", flush=True)


def _in_turns(a, runs):
    """Each grid timed in fresh processes of this checkout and of a.before in turns, a.rounds
    times; per variant the best rate of the rounds. Returns (rows of this code, rows of the other)."""
    import subprocess
    import tempfile

    roots = {"after": ROOT, "before": Path(a.before).resolve()}
    best = {"after": [], "before": []}
    with tempfile.TemporaryDirectory() as tmp:
        for n, cases in runs:
            got = {"after": [], "before": []}
            for k in range(a.rounds):
                for who, root in roots.items():
                    out = Path(tmp) / f"{who}-{n}-{cases}-{k}.json"
                    env = dict(os.environ, MEMBRANE_RATE_CODE=str(root), PYTHONPATH=str(root))
                    subprocess.run([sys.executable, str(Path(__file__).resolve()), "--one", str(n), str(cases),
                                    "--repeats", str(a.repeats), "--json", str(out)],
                                   env=env, check=True, cwd=root, stdout=subprocess.DEVNULL)
                    got[who].append(json.loads(out.read_text()))
            for who in roots:
                row = {"grid": n, "cases": cases, "rounds": a.rounds}
                for variant in VARIANTS:
                    row[variant] = max((r[variant] for r in got[who]), key=lambda r: r["rate_Mnups"])
                best[who].append(_ratios(row))
                _say(row, f"{who:6s} ")
    return best["after"], best["before"]


def _write(path: Path, label: str, rows: list) -> None:
    from taichi_dem.io.export import provenance

    os.makedirs(path.parent, exist_ok=True)
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps({"label": label, "scene": f"Table 1 impact at {SPEED} m/s, first {WINDOW * 1e6:.0f} us",
                               "machine": {"cpus": os.cpu_count(), "processor": platform.processor(),
                                           "python": platform.python_version()},
                               "rows": rows, "provenance": provenance(ROOT)}, indent=1))
    os.replace(tmp, path)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
