"""What fracture over a length costs per step: the Table 1 impact with the paper's strain rule and
with the same rule averaged over l = 6 mm (Material.fracture_length), side by side in one process.

For each kinematics (small; von Karman with resultant links) and grid, both rules run the same
impact at the same dt (the paper's rule's automatic step) from t = 0 over ``--window``, after a
first launch of 3 steps (the compile), in turns, ``--rounds`` times; the rate is M node-updates
per second of the process's CPU time (the machine's other load falls less on it than on the wall
clock), the best of the rounds, and the cost is the paper's rate over the rule's. Two speeds: one
below both rules' limits (the plate bends and yields, few joints break) and one above both (the
plate is perforated: the averages run wherever the cracks are).

    python scenarios/fracture_length_cost.py            # 81 and 161 points (about 5 min)
    python scenarios/fracture_length_cost.py --quick    # 21 points, 20 us, one round

Writes ``fracture_length_cost.json`` to ``--out`` (default ``outputs/fracture_length_cost/``);
``--reference`` copies it to outputs/reference/ (the speed page's table).
"""
from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import taichi_dem as td
from taichi_dem.studies.scenes.ball_impact import TABLE1, table1_case

LENGTH = TABLE1["thickness"]
KINEMATICS_OF = {"small": dict(kinematics="small"),
                 "von_karman_resultant": dict(kinematics="von_karman", section="resultant")}
# (below both rules' limits, above both): the fracture-length study's limits on these kinematics
SPEEDS = {"small": (200.0, 600.0), "von_karman_resultant": (150.0, 300.0)}


def _case(kin: str, n: int, speed: float, rule: str, dt=None):
    extra = {"fracture_length": LENGTH} if rule == "length" else {}
    return table1_case(speed, shape=(n, n), dt=dt, **KINEMATICS_OF[kin], **extra)


def measure(grids, rounds: int, window: float) -> list:
    out = []
    for kin in KINEMATICS_OF:
        for n in grids:
            for speed in SPEEDS[kin]:
                dt = td.Simulation.from_case(_case(kin, n, speed, "paper")).dt
                best = {"paper": 0.0, "length": 0.0}
                broken = {}
                for r in range(rounds):
                    for rule in ("paper", "length"):
                        sim = td.Simulation.from_case(_case(kin, n, speed, rule, dt=dt))
                        try:
                            sim.run(3 * dt, progress=False)
                            steps0 = sim.step_count
                            c0 = time.process_time()
                            sim.run(window, progress=False)
                            cpu = time.process_time() - c0
                            steps = sim.step_count - steps0
                            best[rule] = max(best[rule], n * n * steps / cpu / 1e6)
                            snap = sim.snapshot()
                            broken[rule] = int((~snap["intact_x"]).sum() + (~snap["intact_y"]).sum())
                        finally:
                            sim.close()
                row = {"kinematics": kin, "grid": n, "speed": speed, "dt": dt, "window": window,
                       "rate_paper_Mnups": best["paper"], "rate_length_Mnups": best["length"],
                       "cost": best["paper"] / best["length"], "broken_paper": broken["paper"],
                       "broken_length": broken["length"], "stepping": sim.stepping}
                print(json.dumps(row), flush=True)
                out.append(row)
    return out


DATA = {"cost": "fracture_length_cost.json"}


def table(res, which="cost") -> list:
    lines = ["| kinematics | points | ball [m/s] | paper's rule [M node-updates/s] | over l = "
             f"{1e3 * res['length_m']:g} mm | cost | joints broken at the window's end (paper's / over l) |",
             "|---|---|---|---|---|---|---|"]
    for r in res["rows"]:
        lines.append(f"| {r['kinematics']} | {r['grid']} | {r['speed']:.0f} | {r['rate_paper_Mnups']:.1f} | "
                     f"{r['rate_length_Mnups']:.1f} | {r['cost']:.2f}x | {r['broken_paper']} / {r['broken_length']} |")
    lines += ["", f"({res['rounds']} rounds in turns, best of each, CPU time, {res['window'] * 1e6:.0f} us of the impact "
                  f"from t = 0; {res['machine']})"]
    return lines


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--grids", type=int, nargs="+", default=[81, 161])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--window", type=float, default=100e-6, help="impact time timed [s] (default 100 us)")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default="outputs/fracture_length_cost")
    ap.add_argument("--reference", action="store_true")
    a = ap.parse_args(argv)
    if a.rounds < 1:
        ap.error(f"--rounds must be >= 1, got {a.rounds}")
    if not a.window > 0:
        ap.error(f"--window must be > 0 s, got {a.window!r}")
    if a.quick:
        a.grids, a.rounds, a.window = [21], 1, 20e-6
    out = Path(a.out)
    from taichi_dem.io.export import provenance, register_output, write_json

    try:
        register_output(out, "fracture_length_cost.json")
    except FileExistsError as exc:
        ap.error(str(exc))
    td.init()
    t0 = time.perf_counter()
    rows = measure(a.grids, a.rounds, a.window)
    res = {"length_m": LENGTH, "rounds": a.rounds, "window": a.window, "rows": rows,
           "machine": f"{platform.machine()}, {__import__('os').cpu_count()} cores", "seconds": time.perf_counter() - t0,
           "provenance": provenance(Path(__file__).resolve().parents[1])}
    write_json(out, "fracture_length_cost.json", res)
    print("\n".join(table(res)))
    if a.reference:
        from taichi_dem.studies.scenes._common import copy_to_reference

        copy_to_reference([out / "fracture_length_cost.json"], Path(__file__).resolve().parents[1] / "outputs" / "reference")
    return res


if __name__ == "__main__":
    main()
