"""Speed of taichi_dem on the CPU backend, measured side by side in ONE process.

    python scenarios/benchmark.py            # full run (~3-5 minutes on a 2-core VM)
    python scenarios/benchmark.py --quick    # small grids, fewer repeats (< 1 minute)

What is measured (float64, CPU backend):

* taichi_dem's elastic plate step (simply supported square plate, centre step load) on grids
  21x21 ... 1281x1281, on both stepping paths: "fused" (all steps between two samples in one serial
  launch) and "per_step" (one parallel launch per step). The kernels are the solver's own
  ``advance_fused`` / ``advance_one``, driven the way ``Simulation._advance`` drives them (chunks of
  MAX_CHUNK steps, load table uploaded per chunk). The plate is built with ``PlateSolver`` directly
  and the step dt = 0.9 dx^2/4 sqrt(rho h / D) of the SciPy baseline, because the Lanczos estimate
  of ``Simulation.critical_dt`` takes minutes at 1281x1281 (reported below as a set-up cost);
* the SciPy baseline of the same scheme (``scenarios/scipy_baseline.py``: sparse K = B^T diag(k) B,
  one CSR mat-vec per step), its set-up (building A = diag(dt^2/m) K) subtracted;
* a STREAM triad a = b + s c in Taichi kernels (parallel and single-thread) for the memory roofline;
* the ball impact of the paper's Table 1 (plasticity, fracture, Hertz contact; 21x21, 4000 steps)
  through the public ``Simulation`` API;
* the start-up a user feels, each in a fresh process: import, ``td.init``, building the Simulation
  (compiles the force kernel, estimates the critical step), the first step (compiles the step
  kernels), with an empty offline kernel cache (cold) and again with the cache filled (warm).

Every time is the minimum of several repeats (these VMs drift by up to 2x; min is the least noisy
estimate of what the code costs). Node-updates per second count all n x n nodes, as the baseline
does. Writes ``benchmark.json``, ``benchmark.md`` and ``benchmark.png`` to ``outputs/benchmark/``.
"""
import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scenarios"))

E, RHO, A, H = 71.6e9, 2700.0, 0.12, 0.006         # the Table 1 plate
SS = {e: "simply_supported" for e in ("x0", "x1", "y0", "y1")}
FLOORS = {21: 3.0, 81: 2.0, 321: 1.5, 1281: 3.0}    # the targets (ratios to the baseline)
ROOFLINE_FLOOR = 0.6

# Bytes a taichi_dem elastic plate step moves per node, counted like STREAM counts (each field read
# or written once per pass it appears in, no write-allocate, stencil neighbours hit the cache):
#   bending joints:  read w (8)                          write mx, my (16)
#   twisting joints: read w (8)                          write mt (8)
#   shear + leapfrog: read mx, my, mt, v, w (40)         write v, w (16)
TAICHI_BYTES = {"bending joints": 24, "twisting joints": 16, "shear and leapfrog": 56}
TAICHI_BYTES_PER_NODE = sum(TAICHI_BYTES.values())   # 96
WORKING_SET_BYTES_PER_NODE = 6 * 8                   # w, v, mx, my, mt, force


def _llc_bytes():
    """Size of the last-level cache (Linux sysfs), 32 MB if unknown."""
    best = 0
    for p in Path("/sys/devices/system/cpu/cpu0/cache").glob("index*/size"):
        try:
            txt = p.read_text().strip()
            best = max(best, int(txt[:-1]) * {"K": 1024, "M": 1024 ** 2}[txt[-1]])
        except (OSError, ValueError, KeyError):
            pass
    return best or 32 * 1024 ** 2


# ----------------------------------------------------------------------------- helpers
def _best(fn, repeats):
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _plate(td, n):
    mat = td.Material(young=E, density=RHO, poisson=0.0)
    return td.Plate(size=(A, A), shape=(n, n), thickness=H, material=mat, edges=SS)


def _formula_dt(plate):
    return 0.9 * 0.25 * plate.dx ** 2 * np.sqrt(RHO * H / plate.rigidity)


class TaichiPlate:
    """The solver of an elastic SS plate, driven like Simulation._advance drives it."""

    def __init__(self, td, n, force=1.0):
        from taichi_dem.simulation import MAX_CHUNK
        from taichi_dem.solver import PlateSolver

        self.n, self.chunk = n, MAX_CHUNK
        plate = _plate(td, n)
        self.dt = _formula_dt(plate)
        self.s = PlateSolver(plate, load_nodes=[(n // 2, n // 2)], ball=None, fracture_mode="joint",
                             chunk=MAX_CHUNK, dt=self.dt)
        self.table = np.full((MAX_CHUNK + 1, 1), float(force))
        self.s.load_values.from_numpy(self.table)
        self.s.start()
        self.steps = 0

    def advance(self, stepping, n_steps):
        s, done = self.s, 0
        while done < n_steps:
            k = min(self.chunk, n_steps - done)
            # (a step load's table is uploaded once, in __init__, as Simulation does)
            if stepping == "fused":
                s.advance_fused(0, k, self.steps)
            else:
                for q in range(k):
                    s.advance_one(q, self.steps + q)
            self.steps += k
            done += k

    def centre(self):
        return float(self.s.w[self.n // 2, self.n // 2])

    def close(self):
        self.s.destroy()


class ScipyPlate:
    """The SciPy baseline on the same plate, load and dt."""

    def __init__(self, n, dt, force=1.0):
        import scipy_baseline as sb

        self.sb = sb
        self.n, self.dt = n, dt
        self.asm = sb.assemble(A, A, n, n, H, E, RHO, nu=0.0)
        self.f = np.zeros(n * n)
        self.c = self.asm.node(n // 2, n // 2)
        self.f[self.c] = force
        A_ = self.asm.Kff
        idx = self.asm.free_index.size
        # bytes per free node and step: u += g (24), csr_matvec (indptr, indices, data, x, y in/out),
        # w += u (24)
        self.bytes_per_free_node = (24 + A_.indptr.itemsize + (A_.nnz / idx) * (A_.indices.itemsize + 8)
                                    + 8 + 16 + 24)
        self.free_fraction = idx / (n * n)

    def run(self, n_steps, method="fast"):
        return self.sb.leapfrog(self.asm, self.f, self.dt, n_steps, record_every=max(n_steps, 1),
                                probe_index=self.c, method=method)


def _stream_kernels(ti, n_elements):
    rows = 1024
    n_elements = (n_elements // rows) * rows
    a, b, c = (ti.field(ti.f64, shape=n_elements) for _ in range(3))

    @ti.kernel
    def triad_parallel(s: ti.f64):
        for r in range(n_elements // rows):    # rows in parallel, like the plate kernels
            for q in range(rows):
                i = r * rows + q
                a[i] = b[i] + s * c[i]

    @ti.kernel
    def triad_serial(s: ti.f64):
        ti.loop_config(serialize=True)
        for r in range(n_elements // rows):
            for q in range(rows):
                i = r * rows + q
                a[i] = b[i] + s * c[i]

    b.fill(1.0)
    c.fill(2.0)
    a.fill(0.0)
    return triad_parallel, triad_serial, 24 * n_elements


_STREAM = {}


def stream(ti, repeats, n_elements):
    if n_elements not in _STREAM:   # fields and kernels made once, then reused
        _STREAM[n_elements] = _stream_kernels(ti, n_elements)
    par, ser, nbytes = _STREAM[n_elements]
    par(3.0)
    ser(3.0)
    t_par = _best(lambda: par(3.0), repeats)
    t_ser = _best(lambda: ser(3.0), repeats)
    return {"parallel_GBps": nbytes / t_par / 1e9, "single_thread_GBps": nbytes / t_ser / 1e9,
            "array_MB": nbytes / 3 / 1e6}


# ----------------------------------------------------------------------------- start-up
STARTUP_DRIVER = r'''
import json, sys, time
t0 = time.perf_counter()
import taichi_dem as td
t1 = time.perf_counter()
td.init("cpu", cache_dir=sys.argv[2])
t2 = time.perf_counter()
scene = sys.argv[1]
mat = td.Material(young=71.6e9, density=2700.0, poisson=0.0,
                  yield_stress=505e6 if scene == "impact" else None,
                  fracture_strain=0.09 if scene == "impact" else None)
plate = td.Plate(size=(0.12, 0.12), shape=(21, 21), thickness=0.006, material=mat,
                 edges={e: "simply_supported" for e in ("x0", "x1", "y0", "y1")})
if scene == "impact":
    ball = td.RigidBall(radius=0.01, mass=0.0224, center=(0.06, 0.06, 0.0131), velocity=(0, 0, -200))
    sim = td.Simulation(plate, ball=ball, dt=1e-7)
else:
    sim = td.Simulation(plate, loads=[td.PointLoad(at=(0.06, 0.06), force=1.0)])
t3 = time.perf_counter()
sim.run(sim.dt, samples=1)
t4 = time.perf_counter()
sim.run(101 * sim.dt, samples=1)
t5 = time.perf_counter()
print(json.dumps({"import_s": t1 - t0, "init_s": t2 - t1, "build_simulation_s": t3 - t2,
                  "first_step_s": t4 - t3, "next_100_steps_s": t5 - t4, "to_first_result_s": t4 - t0}))
'''


def startup(scenes):
    out = {}
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    for scene in scenes:
        with tempfile.TemporaryDirectory(prefix="taichi_dem_cache_") as cache:
            rows = {}
            for label in ("cold", "warm"):
                proc = subprocess.run([sys.executable, "-c", STARTUP_DRIVER, scene, cache], cwd=ROOT, env=env,
                                      capture_output=True, text=True, timeout=600)
                if proc.returncode != 0:
                    raise RuntimeError(f"start-up run failed:\n{proc.stderr[-3000:]}")
                rows[label] = json.loads(proc.stdout.strip().splitlines()[-1])
            out[scene] = rows
    return out


# ----------------------------------------------------------------------------- plate throughput
def plate_throughput(td, n, repeats, target_s, stream_fn=None):
    tp = TaichiPlate(td, n)
    sp = ScipyPlate(n, tp.dt)
    # correctness: both from rest, the same steps -> the same centre deflection
    check_steps = 40
    tp.advance("fused", check_steps)
    _, w_sc = sp.run(check_steps)
    agree = abs(tp.centre() - w_sc[-1]) / abs(w_sc[-1])
    # compile both paths, then size the runs to ~target_s each
    tp.advance("per_step", 2)
    sizes = {}
    for stepping in ("fused", "per_step"):
        t0 = time.perf_counter()
        tp.advance(stepping, 8)
        per = (time.perf_counter() - t0) / 8
        sizes[stepping] = int(np.clip(target_s / per, 8, 200_000))
    t_setup = {}
    for key, method in (("scipy", "fast"), ("scipy_plain", "plain")):
        t_setup[key] = _best(lambda: sp.run(1, method), 2)
        t0 = time.perf_counter()
        sp.run(9, method)
        per = max((time.perf_counter() - t0 - t_setup[key]) / 8, 1e-7)
        sizes[key] = int(np.clip(target_s / per, 8, 200_000))
    best = {k: np.inf for k in sizes}
    streams = []
    for _ in range(repeats):   # interleaved, so that a drift of the VM hits all three alike
        for stepping in ("fused", "per_step"):
            t0 = time.perf_counter()
            tp.advance(stepping, sizes[stepping])
            best[stepping] = min(best[stepping], (time.perf_counter() - t0) / sizes[stepping])
        for key, method in (("scipy", "fast"), ("scipy_plain", "plain")):
            t_setup[key] = min(t_setup[key], _best(lambda: sp.run(1, method), 1))
            t0 = time.perf_counter()
            sp.run(sizes[key], method)
            best[key] = min(best[key], (time.perf_counter() - t0 - t_setup[key]) / (sizes[key] - 1))
        if stream_fn is not None:
            streams.append(stream_fn())
    tp.close()
    nodes = n * n
    row = {"n": n, "nodes": nodes, "agreement_with_scipy": agree,
           "steps_timed": sizes, "scipy_setup_s": t_setup,
           "taichi_fused_Mnups": nodes / best["fused"] / 1e6,
           "taichi_per_step_Mnups": nodes / best["per_step"] / 1e6,
           "scipy_Mnups": nodes / best["scipy"] / 1e6,
           "scipy_plain_Mnups": nodes / best["scipy_plain"] / 1e6,
           "scipy_bytes_per_node": sp.bytes_per_free_node * sp.free_fraction}
    row["taichi_best_path"] = "fused" if row["taichi_fused_Mnups"] >= row["taichi_per_step_Mnups"] else "per_step"
    row["taichi_best_Mnups"] = max(row["taichi_fused_Mnups"], row["taichi_per_step_Mnups"])
    row["ratio_to_scipy"] = row["taichi_best_Mnups"] / row["scipy_Mnups"]
    row["ratio_to_scipy_plain"] = row["taichi_best_Mnups"] / row["scipy_plain_Mnups"]
    row["taichi_GBps"] = row["taichi_best_Mnups"] * 1e6 * TAICHI_BYTES_PER_NODE / 1e9
    row["scipy_GBps"] = row["scipy_Mnups"] * 1e6 * row["scipy_bytes_per_node"] / 1e9
    if streams:
        row["stream_during"] = streams
    return row


# ----------------------------------------------------------------------------- impact (Table 1)
def impact(td, repeats, steps=4000):
    out = {}
    for stepping in ("fused", "per_step"):
        best, info = np.inf, None
        for _ in range(repeats):
            mat = td.Material(young=71.6e9, density=2700.0, poisson=0.0, yield_stress=505e6, fracture_strain=0.09)
            plate = td.Plate(size=(0.12, 0.12), shape=(21, 21), thickness=0.006, material=mat, edges=SS)
            ball = td.RigidBall(radius=0.01, mass=0.0224, center=(0.06, 0.06, 0.0131), velocity=(0.0, 0.0, -200.0))
            sim = td.Simulation(plate, ball=ball, dt=1e-7, stepping=stepping)
            sim.run(sim.dt, samples=1)                       # compiles (offline cache) the step kernels
            t0 = time.perf_counter()
            res = sim.run((steps + 1) * sim.dt, samples=40)  # 4000 steps, 40 energy samples
            el = time.perf_counter() - t0
            if el < best:
                best = el
                info = {"broken_joints": float(res.series["broken_joints"][-1]),
                        "yielded_joints": float(res.series["yielded_joints"][-1]),
                        "max_energy_error": float(np.max(np.abs(res.series["energy_error"]))),
                        "ball_vz_end": float(res.ball_velocity[-1, 2])}
            sim.close()
        out[stepping] = {"steps": steps, "seconds": best, "Mnups": 441 * steps / best / 1e6, **info}
    return out


# ----------------------------------------------------------------------------- report
def markdown(res) -> str:
    L = []
    roof = res["roofline_GBps"]
    L.append(f"Elastic plate step (simply supported square plate, centre step load, float64), "
             f"{res['machine']['cpus']} CPUs, Taichi {res['machine']['taichi']}; million node-updates per second "
             f"(min of {res['repeats']} repeats, all n x n nodes counted).")
    L.append("")
    L.append("| grid | taichi_dem fused | taichi_dem per_step | SciPy tuned | SciPy plain | ratio to tuned (path) "
             "| ratio to plain | floor | GB/s counted | of STREAM, same footprint | of STREAM, 1.6 GB |")
    L.append("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in res["plate"]:
        fl = FLOORS.get(r["n"])
        same = f"{r['roofline_fraction']:.0%}" if "roofline_fraction" in r else "-"
        L.append(f"| {r['n']} x {r['n']} | {r['taichi_fused_Mnups']:.0f} | {r['taichi_per_step_Mnups']:.0f} | "
                 f"{r['scipy_Mnups']:.0f} | {r['scipy_plain_Mnups']:.0f} | **{r['ratio_to_scipy']:.1f}x** "
                 f"({r['taichi_best_path']}) | {r['ratio_to_scipy_plain']:.1f}x | {'%.1fx' % fl if fl else '-'} | "
                 f"{r['taichi_GBps']:.1f} | {same} | {r['roofline_fraction_dram']:.0%} |")
    L.append("")
    L.append("SciPy tuned: the baseline's default (preallocated arrays, scaled velocity, one `csr_matvec` "
             "accumulating into the update); SciPy plain: the textbook loop `f = f_ext - K @ w; v += dt f / m; "
             "w += dt v` (the baseline PERFORMANCE.md describes). Floors are judged against the tuned one.")
    L.append("")
    L.append(f"Roofline: STREAM triad in a Taichi kernel, {roof:.1f} GB/s with 3 arrays of "
             f"{res['stream_summary']['dram_arrays_MB'] / 3:.0f} MB (parallel "
             f"{res['stream_summary']['parallel_GBps']:.1f}, single thread "
             f"{res['stream_summary']['single_thread_GBps']:.1f} GB/s), and, for the grids from 321 on, a triad with "
             f"the plate's own footprint ({WORKING_SET_BYTES_PER_NODE} B per node: 6 float64 fields) measured "
             f"between its repeats. The host's {res['machine']['llc_MB']:.0f} MB L3 is shared with other VMs, "
             f"so which footprints stay in cache is not known in advance: the same-footprint triad is the "
             f"bandwidth the plate's data can actually get. Bytes per node-step are counted like STREAM counts "
             f"them: each field read or written once per pass "
             f"({', '.join(f'{k} {v} B' for k, v in TAICHI_BYTES.items())}); the SciPy baseline moves about "
             f"{res['plate'][-1]['scipy_bytes_per_node']:.0f} B per node-step (CSR mat-vec plus two vector updates).")
    imp = res["impact"]
    L.append("")
    L.append("Ball impact, Table 1 of the paper (21 x 21, plasticity, fracture, Hertz contact, dt = 1e-7 s, "
             "4000 steps, 40 energy samples):")
    L.append("")
    L.append("| path | stepping time | M node-updates/s | joints broken | max energy error |")
    L.append("|---|---:|---:|---:|---:|")
    for k, v in imp.items():
        L.append(f"| {k} | {v['seconds'] * 1e3:.0f} ms | {v['Mnups']:.0f} | {v['broken_joints']:.0f} | "
                 f"{v['max_energy_error']:.1e} |")
    L.append("")
    L.append("Start-up a user feels (fresh process, 21 x 21 scenes; cold = empty offline kernel cache):")
    L.append("")
    L.append("| scene | cache | import | td.init | build Simulation | first step | to first result |")
    L.append("|---|---|---:|---:|---:|---:|---:|")
    for scene, rows in res["startup"].items():
        for label, v in rows.items():
            L.append(f"| {scene} | {label} | {v['import_s']:.2f} s | {v['init_s']:.2f} s | "
                     f"{v['build_simulation_s']:.2f} s | {v['first_step_s']:.2f} s | {v['to_first_result_s']:.2f} s |")
    return "\n".join(L) + "\n"


def chart(res, folder):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from taichi_dem.export import save_figure

    rows = res["plate"]
    x = np.arange(len(rows))
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    w = 0.2
    ax.bar(x - 1.5 * w, [r["taichi_fused_Mnups"] for r in rows], w, label="taichi_dem, fused (serial launch)")
    ax.bar(x - 0.5 * w, [r["taichi_per_step_Mnups"] for r in rows], w, label="taichi_dem, per_step (parallel)")
    ax.bar(x + 0.5 * w, [r["scipy_Mnups"] for r in rows], w, color="0.35", label="SciPy baseline, tuned")
    ax.bar(x + 1.5 * w, [r["scipy_plain_Mnups"] for r in rows], w, color="0.7", label="SciPy baseline, plain")
    roof = res["roofline_GBps"] * 1e9 / TAICHI_BYTES_PER_NODE / 1e6
    ax.axhline(roof, color="k", ls="--", lw=1,
               label=f"bandwidth ceiling: STREAM (1.6 GB) {res['roofline_GBps']:.0f} GB/s / {TAICHI_BYTES_PER_NODE} B")
    for xi, r in zip(x, rows):
        if "stream_same_footprint_GBps" in r:
            c = r["stream_same_footprint_GBps"] * 1e9 / TAICHI_BYTES_PER_NODE / 1e6
            ax.plot([xi - 2 * w, xi + 2 * w], [c, c], color="C3", lw=1.5,
                    label="ceiling at the plate's own footprint" if xi == x[-1] else None)
    for xi, r in zip(x, rows):
        ax.text(xi, r["taichi_best_Mnups"] * 1.03, f"{r['ratio_to_scipy']:.1f}x", ha="center", fontsize=8)
    ax.set_xticks(x, [f"{r['n']}x{r['n']}" for r in rows])
    ax.set_ylabel("million node-updates per second")
    ax.set_title("Elastic plate step, float64, CPU (min of repeats)")
    ax.legend(fontsize=7.5, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=2)
    ax.set_ylim(0, max([r["taichi_best_Mnups"] for r in rows] + [roof]
                       + [r.get("stream_same_footprint_GBps", 0) * 1e9 / TAICHI_BYTES_PER_NODE / 1e6
                          for r in rows]) * 1.35)
    save_figure(fig, folder, "benchmark.png")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="small grids, fewer repeats (< 1 minute)")
    ap.add_argument("--out", default=str(ROOT / "outputs" / "benchmark"), help="output folder")
    ap.add_argument("--repeats", type=int, default=None, help="timed repeats per measurement (min is kept)")
    args = ap.parse_args(argv)
    quick = args.quick
    repeats = args.repeats or (2 if quick else 5)
    sizes = (21, 81) if quick else (21, 81, 321, 641, 1281)
    target_s = 0.04 if quick else 0.25
    t_start = time.perf_counter()

    from taichi_dem.export import atomic_write, prepare_out_dir, register_output, write_json

    out = prepare_out_dir(args.out, overwrite=True)
    print("start-up (fresh processes) ...", flush=True)
    start = startup(("elastic",) if quick else ("elastic", "impact"))
    print(f"  done at {time.perf_counter() - t_start:.0f} s", flush=True)

    import taichi as ti

    import taichi_dem as td

    td.init("cpu")
    # The memory roofline: a STREAM triad far beyond any cache share (3 arrays of 0.5 GB; the host's
    # L3 is large and shared, so a VM's share of it is unknown), and one with the same footprint as
    # each large plate (3 arrays, 48 B per plate node in all), measured interleaved with that plate.
    n_dram = (1 << 24) if quick else (1 << 26)
    streams = [dict(stream(ti, repeats, n_dram), footprint="dram")]
    print(f"STREAM triad ({3 * streams[0]['array_MB']:.0f} MB): {streams[0]['parallel_GBps']:.1f} GB/s parallel, "
          f"{streams[0]['single_thread_GBps']:.1f} GB/s one thread", flush=True)
    plate_rows = []
    for n in sizes:
        n_same = 2 * n * n
        stream_fn = (lambda n_same=n_same: stream(ti, 2, n_same)) if n >= 321 else None
        r = plate_throughput(td, n, repeats, target_s, stream_fn)
        same = r.pop("stream_during", [])
        if same:
            r["stream_same_footprint_GBps"] = max(max(x["parallel_GBps"], x["single_thread_GBps"]) for x in same)
            streams += [dict(x, footprint=f"plate {n}") for x in same]
        plate_rows.append(r)
        print(f"{n:5d} x {n:<5d} taichi fused {r['taichi_fused_Mnups']:7.1f}  per_step {r['taichi_per_step_Mnups']:7.1f}"
              f"  scipy {r['scipy_Mnups']:6.1f} (plain {r['scipy_plain_Mnups']:6.1f}) M node-updates/s  ratio {r['ratio_to_scipy']:.2f}  "
              f"(agree {r['agreement_with_scipy']:.1e})", flush=True)
    streams.append(dict(stream(ti, repeats, n_dram), footprint="dram"))
    roof = max(max(s["parallel_GBps"], s["single_thread_GBps"]) for s in streams if s["footprint"] == "dram")
    print(f"ball impact (Table 1) ... ({time.perf_counter() - t_start:.0f} s)", flush=True)
    imp = impact(td, 2 if quick else 3)
    print(f"  done at {time.perf_counter() - t_start:.0f} s", flush=True)
    res = {
        "quick": quick, "repeats": repeats,
        "machine": {"cpus": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version(),
                    "taichi": ".".join(map(str, ti.__version__)), "numpy": np.__version__,
                    "llc_MB": _llc_bytes() / 1e6},
        "taichi_bytes_per_node_step": TAICHI_BYTES_PER_NODE, "taichi_bytes_breakdown": TAICHI_BYTES,
        "stream": streams,
        "stream_summary": {"parallel_GBps": max(s["parallel_GBps"] for s in streams if s["footprint"] == "dram"),
                           "single_thread_GBps": max(s["single_thread_GBps"] for s in streams
                                                     if s["footprint"] == "dram"),
                           "dram_arrays_MB": 3 * streams[0]["array_MB"]},
        "roofline_GBps": roof,
        "plate": plate_rows, "impact": imp, "startup": start,
        "floors": {"ratio": FLOORS, "roofline_fraction_at_1281": ROOFLINE_FLOOR},
    }
    for r in plate_rows:
        r["roofline_fraction_dram"] = r["taichi_GBps"] / roof
        if "stream_same_footprint_GBps" in r:
            r["roofline_fraction"] = r["taichi_GBps"] / r["stream_same_footprint_GBps"]
        if r["n"] in FLOORS:
            r["meets_floor"] = bool(r["ratio_to_scipy"] >= FLOORS[r["n"]])
            r["meets_floor_vs_plain"] = bool(r["ratio_to_scipy_plain"] >= FLOORS[r["n"]])
    res["wall_time_s"] = time.perf_counter() - t_start
    write_json(out, "benchmark.json", res)
    md = markdown(res)
    with atomic_write(register_output(out, "benchmark.md")) as f:
        f.write(md)
    chart(res, out)
    print()
    print(md)
    print(f"wrote {out}/benchmark.json, benchmark.md, benchmark.png in {res['wall_time_s']:.0f} s")
    return res


if __name__ == "__main__":
    main()
