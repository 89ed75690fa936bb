"""Where the von Karman impact's step time goes: the same scene with the physics switched on one
piece at a time, timed side by side in ONE process.

    python scenarios/membrane_cost.py              # 41, 81 and 121 points a side (~5 min with a cold kernel cache)
    python scenarios/membrane_cost.py --grids 41   # one grid
    python scenarios/membrane_cost.py --reference  # write the docs' numbers (outputs/reference/)

The scene is the paper's Table 1 impact at 250 m/s (Hertz contact, the ball at the centre node),
each variant at its own default time step, one case, fused stepping (the whole case on one
thread), Taichi on one CPU thread:

- ``small``: the paper's model (moment-angle joints with plasticity and fracture);
- ``vk_elastic``: membrane action, elastic, unbreakable (axial joints beside the bending joints);
- ``vk_sections``: membrane action, elastic, breakable (the links' section points, closed form);
- ``vk_full``: membrane action with plasticity and fracture (layered section points: the study's
  model);
- ``vk_resultant``: the same physics with resultant links (``section="resultant"``: the paper's
  moment-angle joints beside axial links that yield in N; no section points).

The variants advance in turns through windows of 10 us of simulated time up to 80 us, so the
machine's drift (these VMs wander by up to 2x within minutes) falls on all of them alike; the
cost is nanoseconds per node and step. The differences between successive variants are what the
membrane joints, the section points and the layered plasticity each cost. Writes
``membrane_cost.json`` to ``--out`` (default ``outputs/membrane_cost/``).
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

SPEED = 250.0
WINDOW = 10e-6       # each turn [s of simulated time]
WINDOWS = 8
VARIANTS = {"small": ("small", {}), "vk_elastic": ("von_karman", dict(plastic=False, breakable=False)),
            "vk_sections": ("von_karman", dict(plastic=False)), "vk_full": ("von_karman", {}),
            "vk_resultant": ("von_karman", dict(section="resultant"))}
LABELS = {"small": "small mode (the paper's joints)", "vk_elastic": "von Karman, elastic, unbreakable",
          "vk_sections": "von Karman, elastic, breakable (section points)",
          "vk_full": "von Karman, plastic and breakable (layered sections)",
          "vk_resultant": "von Karman, plastic and breakable (resultant links)"}


def measure(n: int) -> dict:
    import taichi_dem as td
    from taichi_dem.studies.scenes.ball_impact import table1_case

    ens, dts, first = {}, {}, {}
    for name, (kin, kw) in VARIANTS.items():
        ens[name] = td.Ensemble([table1_case(SPEED, shape=(n, n), dt=None, kinematics=kin, **kw)], stepping="fused")
        dts[name] = float(ens[name].dt[0])
        t0 = time.perf_counter()
        ens[name].run(3 * dts[name], samples=1)
        first[name] = time.perf_counter() - t0
    ns = {name: [] for name in VARIANTS}
    for k in range(WINDOWS):
        t1 = (k + 1) * WINDOW
        for name, e in ens.items():
            t0 = time.perf_counter()
            e.run(t1, samples=1)
            wall = time.perf_counter() - t0
            steps = (t1 - max(k * WINDOW, 3 * dts[name])) / dts[name]
            ns[name].append(wall / steps / (n * n) * 1e9)
    for e in ens.values():
        e.close()
    return {"grid": n, "dt_s": dts, "first_launch_s": first, "ns_per_node_step": ns,
            "mean": {name: sum(v) / len(v) for name, v in ns.items()}}


#: the speed page's block (docs/speed.md), from outputs/reference/ (scenarios/study_pages.py)
DATA = {"cost": "membrane_cost.json", "findings": "membrane_cost.json"}   # findings: the page's words


def findings(res) -> list:
    """The speed page's reading of the small mode's out-of-line figure on the coarsest grid: its
    mean, its windows' median and largest, against the finer grids (raises where it is no longer
    out of line)."""
    import statistics

    rows = sorted(res["rows"], key=lambda r: r["grid"])
    first, rest = rows[0], rows[1:]
    mean, windows = first["mean"]["small"], first["ns_per_node_step"]["small"]
    finer = [r["mean"]["small"] for r in rest]
    if not mean > 3 * max(finer):
        raise ValueError(f"the small mode on {first['grid']} x {first['grid']} ({mean:.0f} ns) is no longer out of "
                         f"line with the finer grids ({finer})")
    span = f"{min(finer):.0f}-{max(finer):.0f}" if f"{min(finer):.0f}" != f"{max(finer):.0f}" else f"{min(finer):.0f}"
    return [f"The last column is the resultant links (`section=\"resultant\"`) on the same impact. The small "
            f"mode's figure on {first['grid']} x {first['grid']} is out of line with the rest ({mean:.0f} ns in this "
            f"run, against {span} on the finer grids; the median of its {len(windows)} windows is "
            f"{statistics.median(windows):.0f} ns, one window took {max(windows):.0f}): its {WINDOW * 1e6:.0f} us "
            "windows are the shortest of the table (the fewest steps, a few milliseconds each), so whatever a window "
            "costs besides its steps weighs most there."]


def table(res, which="cost") -> list:
    """The speed page's table: mean ns per node and step of each variant per grid, and each
    variant's share of the full von Karman step."""
    if which == "findings":
        return findings(res)
    have = [v for v in VARIANTS if all(v in r["mean"] for r in res["rows"])]   # (older files: four variants)
    rows = ["| grid | " + " | ".join(LABELS[v] for v in have) + " |", "|---|" + "---:|" * len(have)]
    for r in res["rows"]:
        full = r["mean"]["vk_full"]
        cells = [f"{r['mean'][v]:.0f} ({r['mean'][v] / full:.0%})" for v in have]
        rows.append(f"| {r['grid']} x {r['grid']} | " + " | ".join(cells) + " |")
    rows += ["", f"*ns per node and step, the mean over {WINDOWS} windows of {WINDOW * 1e6:.0f} us (in brackets: of the "
                 f"full von Karman step); one thread, {res['machine']['cpus']}-core machine.*"]
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--grids", type=int, nargs="+", default=[41, 81, 121])
    ap.add_argument("--out", default=str(ROOT / "outputs" / "membrane_cost"))
    ap.add_argument("--reference", action="store_true", help="also copy the JSON to outputs/reference/ (the docs')")
    ap.add_argument("--tables", action="store_true", help="print the docs' table from the JSON in --out and stop")
    a = ap.parse_args(argv)
    path = Path(a.out) / "membrane_cost.json"
    if a.tables:
        print("\n".join(table(json.loads(path.read_text()))))
        return
    import taichi_dem as td

    td.init("cpu", cpu_max_num_threads=1)
    rows = []
    for n in a.grids:
        r = measure(n)
        rows.append(r)
        print(f"{n} x {n}: " + ", ".join(f"{v} {r['mean'][v]:.0f}" for v in VARIANTS) + " ns per node-step", flush=True)
    from taichi_dem.io.export import provenance

    os.makedirs(a.out, exist_ok=True)
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps({"scene": f"Table 1 impact at {SPEED} m/s, first {WINDOW * WINDOWS * 1e6:.0f} us",
                               "machine": {"cpus": os.cpu_count(), "processor": platform.processor(),
                                           "python": platform.python_version()},
                               "rows": rows, "provenance": provenance(ROOT)}, indent=1))
    os.replace(tmp, path)
    print(f"wrote {path}")
    if a.reference:
        from taichi_dem.studies.scenes._common import copy_to_reference

        copy_to_reference([path], ROOT / "outputs" / "reference")


if __name__ == "__main__":
    main()
