"""How fast the von Karman impact runs next to the paper's small-deflection impact, in ONE process.

    python scenarios/membrane_rate.py             # 21 x 21 (1 and 64 cases), 81 x 81, 161 x 161 (~10 min)
    python scenarios/membrane_rate.py --quick     # 21 x 21 only (~3 min with a cold kernel cache)
    python scenarios/membrane_rate.py --reference # write the docs' numbers (outputs/reference/)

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
"""
import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

WINDOW = 60e-6     # the physical time timed [s]
SPEED = 250.0      # the ball's speed [m/s]
MIN_UPDATES = 10_000_000   # at least these many node-updates per timing (a short run times its launch)


VARIANTS = {"small": dict(kinematics="small"), "von_karman": dict(kinematics="von_karman"),
            "resultant": dict(kinematics="von_karman", section="resultant")}


def rate(n: int, cases: int, variant: str, repeats: int) -> dict:
    import taichi_dem as td
    from taichi_dem.studies.scenes.ball_impact import table1_case

    best, first = None, None
    for _ in range(repeats):
        ens = td.Ensemble([table1_case(SPEED + 0.01 * k, shape=(n, n), dt=None, **VARIANTS[variant])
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


#: the speed page's block (docs/speed.md): this code's run beside the run of the code before the
#: sections kept an elastic range, both kept in outputs/reference/ (scenarios/study_pages.py)
DATA = {"rate": ("membrane_rate.json", "membrane_rate_before.json")}


def table(res, which="rate") -> list:
    """The speed page's table, M node-updates/s per grid and kinematics, from the JSON of this run
    and of the run before (``res`` = the two, as DATA names them)."""
    after, before = res
    old = {(r["grid"], r["cases"]): r for r in before["rows"]}
    rows = ["| grid | small | von Karman, layered | ratio | von Karman, resultant | ratio | before: small | "
            "before: von Karman | before: ratio |",
            "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in after["rows"]:
        what = f"{r['grid']} x {r['grid']}" + ("" if r["cases"] == 1 and r["grid"] > 21 else
                                              ", one case" if r["cases"] == 1 else
                                              f", {r['cases']} cases in one ensemble")
        b = old.get((r["grid"], r["cases"]))
        cells = [f"{r['small']['rate_Mnups']:#.3g}", f"{r['von_karman']['rate_Mnups']:#.3g}", f"{r['ratio']:.2f}"]
        cells += ([f"{r['resultant']['rate_Mnups']:#.3g}", f"{r['ratio_resultant']:.2f}"] if "resultant" in r
                  else ["-", "-"])
        cells += ([f"{b['small']['rate_Mnups']:#.3g}", f"{b['von_karman']['rate_Mnups']:#.3g}", f"{b['ratio']:.2f}"]
                  if b else ["-", "-", "-"])
        rows.append(f"| {what} | " + " | ".join(cells) + " |")
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="21 x 21 only")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--out", default=str(ROOT / "outputs" / "membrane_rate"))
    ap.add_argument("--reference", action="store_true", help="write into outputs/reference/ (the docs' numbers)")
    ap.add_argument("--label", default="", help="a name for this run, kept in the JSON (e.g. the commit)")
    a = ap.parse_args(argv)
    if a.reference:
        a.out = str(ROOT / "outputs" / "reference")
    import taichi_dem as td

    td.init("cpu")
    runs = [(21, 1), (21, 64)] + ([] if a.quick else [(81, 1), (161, 1)])
    rows = []
    for n, cases in runs:
        reps = a.repeats if n * n * cases <= 81 * 81 else 1
        row = {"grid": n, "cases": cases}
        for variant in VARIANTS:
            row[variant] = rate(n, cases, variant, reps)
        row["ratio"] = row["von_karman"]["rate_Mnups"] / row["small"]["rate_Mnups"]
        row["ratio_resultant"] = row["resultant"]["rate_Mnups"] / row["small"]["rate_Mnups"]
        rows.append(row)
        print(f"{n:4d} x {n:<4d} {cases:3d} case(s): small {row['small']['rate_Mnups']:6.2f}, von Karman layered "
              f"{row['von_karman']['rate_Mnups']:6.2f} (ratio {row['ratio']:.3f}), resultant "
              f"{row['resultant']['rate_Mnups']:6.2f} M node-updates/s (ratio {row['ratio_resultant']:.3f})",
              flush=True)
    os.makedirs(a.out, exist_ok=True)
    path = Path(a.out) / "membrane_rate.json"
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps({"label": a.label, "scene": f"Table 1 impact at {SPEED} m/s, first {WINDOW * 1e6:.0f} us",
                               "machine": {"cpus": os.cpu_count(), "processor": platform.processor(),
                                           "python": platform.python_version()},
                               "rows": rows}, indent=1))
    os.replace(tmp, path)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
