"""What Taichi's own IR optimisations cost and give: cold compile time and run time per scene.

    python scenarios/compile_options.py            # about 10 minutes on 2 cores (cold compiles)
    python scenarios/compile_options.py --quick    # the elastic plate and the small-mode impact only

Each scene runs in a fresh process with the offline kernel cache off, twice: with Taichi's
advanced_optimization on (Taichi's default) and off. It records the first run's wall time (the
compile of every kernel the run needs, plus a few steps) and the best of three timed runs.
taichi_dem.program switches the optimisations off for the scenes with plasticity, fracture, a ball
or von Karman kinematics and keeps them for elastic plates; this is the measurement behind that.

Writes ``compile_options.json`` to ``outputs/compile_options/``.
"""
import argparse
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CHILD = r'''
import json, sys, time
import numpy as np
sys.path.insert(0, {root!r})
import taichi as ti
import taichi_dem as td
from taichi_dem import program
program.Program._compile_options = lambda self: None        # Taichi's default for every kernel
td.init(offline_cache=False)
ti.lang.impl.current_cfg().advanced_optimization = {advanced!r}
scene = {scene!r}
if scene == "elastic_21":
    mat = td.Material(young=70e9, density=2700.0, poisson=0.3)
    ss = {{e: "simply_supported" for e in ("x0", "x1", "y0", "y1")}}
    plate = td.Plate(size=(1.0, 1.0), shape=(21, 21), thickness=0.01, material=mat, edges=ss)
    sim = td.Simulation(plate, loads=[td.PointLoad(at=(0.5, 0.5), force=100.0)])
    steps = 20000
else:
    from taichi_dem.scenes.ball_impact import table1_simulation
    sim = table1_simulation(200.0, dt=None, kinematics="von_karman" if scene == "impact_von_karman" else "small")
    steps = int(320e-6 / sim.dt)
t0 = time.perf_counter()
sim.run(5 * sim.dt, samples=2)
first = time.perf_counter() - t0
best = 1e9
for _ in range(3):
    t0 = time.perf_counter()
    sim.run(sim.time + steps * sim.dt, samples=10)
    best = min(best, time.perf_counter() - t0)
print("RESULT", json.dumps({{"first_run_s": first, "run_s": best, "steps": steps, "nodes": sim.plate.nx * sim.plate.ny}}))
'''


def measure(scene, advanced):
    code = CHILD.format(root=str(ROOT), scene=scene, advanced=advanced)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    line = [ln for ln in out.stdout.splitlines() if ln.startswith("RESULT ")][-1]
    return json.loads(line[len("RESULT "):])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default=str(ROOT / "outputs" / "compile_options"))
    args = ap.parse_args(argv)
    scenes = ["elastic_21", "impact_small"] + ([] if args.quick else ["impact_von_karman"])
    res = {}
    for scene in scenes:
        res[scene] = {}
        for advanced in (True, False):
            r = measure(scene, advanced)
            r["node_updates_per_s"] = r["steps"] * r["nodes"] / r["run_s"]
            res[scene]["on" if advanced else "off"] = r
            print(f"{scene:18s} advanced_optimization={'on ' if advanced else 'off'}: first run (compile) "
                  f"{r['first_run_s']:6.1f} s, run {r['run_s'] * 1e3:8.1f} ms ({r['node_updates_per_s'] / 1e6:.0f} M node-updates/s)",
                  flush=True)
        on, off = res[scene]["on"], res[scene]["off"]
        res[scene]["compile_ratio_on_over_off"] = on["first_run_s"] / off["first_run_s"]
        res[scene]["run_ratio_off_over_on"] = off["run_s"] / on["run_s"]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    tmp = out / "compile_options.json.part"
    tmp.write_text(json.dumps(res, indent=1))
    tmp.replace(out / "compile_options.json")
    return res


if __name__ == "__main__":
    main()
