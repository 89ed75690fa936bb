"""Is the ball impact of Table 1 converged? The same impact with a smaller time step, and on finer grids.

    python scenarios/impact_convergence.py           # well under a minute (one Ensemble)
    python scenarios/impact_convergence.py --quick   # fewer runs

(a) Time step: the 21 x 21 Table 1 plate at dt = 1e-7 s (the paper's), 5e-8 and 2.5e-8 s.
(b) Grid: the same plate and ball with 21, 31, 41 and 61 points a side (dt = 1e-7 s, 5e-8 s at 61,
    below each grid's critical step). Everything physical stays the same: the fracture angle
    theta_d = 2 eps_d d_e / h scales with the spacing, so the critical curvature is the same on
    every grid; the element spheres (radius dx/2) shrink with the spacing, which changes how the
    ball meets the plate.

Both at 200 m/s (the paper's speed) and 400 m/s (above every option's ballistic limit). Writes
``impact_convergence.png`` and ``impact_convergence.json`` to ``outputs/impact_convergence/``.
"""
import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

T_END = 400e-6


def impact_runs(specs, t_end=T_END):
    """Table 1 impacts (speed, dt, points a side) as one Ensemble (the runs of a grid share one
    compiled program and one launch); the numbers a user would compare between two set-ups."""
    import types

    import taichi_dem as td
    from taichi_dem.studies.scenes.ball_impact import outcome, table1_case

    cases = [table1_case(speed, dt=dt, shape=(n, n)) for speed, dt, n in specs]
    ens = td.Ensemble(cases)
    results = ens.run(t_end, samples=400)
    rows = []
    for k, ((speed, dt, n), case, res) in enumerate(zip(specs, cases, results)):
        view = types.SimpleNamespace(ball=case.ball, plate=case.plate, snapshot=lambda k=k: ens.snapshot(k))
        o = outcome(res, view)
        s = res.series
        broken = np.flatnonzero(s["broken_joints"] > 0)
        rows.append({"speed": speed, "dt": dt, "points": n, "outcome": o["outcome"],
                     "residual_speed": o["residual_speed"], "final_ball_vz": o["final_ball_vz"],
                     "first_fracture_us": float(res.t[broken[0]] * 1e6) if broken.size else None,
                     "broken_joints": float(s["broken_joints"][-1]), "plastic_work": float(s["plastic_work"][-1]),
                     "fracture_energy": float(s["fracture_energy"][-1]),
                     "max_energy_error": float(np.max(np.abs(s["energy_error"]))),
                     "wall_time_s": res.info["wall_time_s"]})
    ens.close()
    return rows


def impact_run(speed, dt, n, t_end=T_END):
    """One Table 1 impact (see :func:`impact_runs`)."""
    return impact_runs([(speed, dt, n)], t_end)[0]


#: the JSON of each data block of the study page (scenarios/study_pages.py): the findings also
#: read the large-deflection study's small-mode limits on 21 and 41 points
DATA = {"time_step": "impact_convergence.json", "grid": "impact_convergence.json",
        "findings": ("impact_convergence.json", "large_deflection.json")}


def _findings(res, limits) -> list:
    """The page's two findings in words, from the study's JSON (``res``) and the large-deflection
    study's (``limits``); a rerun whose data no longer bear the words stops the rewrite."""
    ts, grid = res["time_step"], res["grid"]
    speeds = sorted({r["speed"] for r in ts})
    lo, hi = speeds[0], speeds[-1]
    by = lambda rows, v: [r for r in rows if r["speed"] == v]
    for v in speeds:
        rs = by(ts, v)
        if len({r["outcome"] for r in rs}) != 1 or len({r["broken_joints"] for r in rs}) != 1:
            raise ValueError(f"halving the step changes the outcome or the broken joints at {v} m/s")
    wp = [abs(r["plastic_work"] / by(ts, r["speed"])[0]["plastic_work"] - 1) for r in ts]
    vz_lo = sorted({f"{r['final_ball_vz']:+.1f}" for r in by(ts, lo)})
    res_hi = sorted(r["residual_speed"] for r in by(ts, hi))
    if {r["outcome"] for r in by(grid, lo)} != {"stopped"} or {r["outcome"] for r in by(grid, hi)} != {"perforation"}:
        raise ValueError("the grid study's outcomes are no longer stopped at the lower speed, through at the higher")
    g_hi = sorted(by(grid, hi), key=lambda r: r["points"])
    pts = [r["points"] for r in sorted(grid, key=lambda r: r["points"])]
    v = {n: limits["limits"][f"small/{n}"]["v_bl"] for n in (21, 41)}
    if not all(250.0 < x < 300.0 for x in v.values()):
        raise ValueError(f"the small-mode limits on 21 and 41 points left 250-300 m/s: {v}")
    fmt = lambda x: f"{x:.1f}"
    residuals = ", ".join(f"{r['residual_speed']:.0f}" for r in g_hi)
    grids = ", ".join(str(r["points"]) for r in g_hi)
    return [
        f"- **Time step: converged at the paper's {('%g' % ts[0]['dt']).replace('e-0', 'e-')} s.** Halving it twice leaves the outcome, the "
        f"ball's final speed ({' to '.join(vz_lo)} m/s at {lo:.0f} m/s, {fmt(res_hi[0])}-{fmt(res_hi[-1])} m/s "
        f"residual at {hi:.0f} m/s), the set of broken joints and the plastic work (within "
        f"{100 * max(wp):.1g} %) unchanged; the ledger's closure drops as $\\Delta t^2$. `tests/test_impact.py` "
        f"checks this.",
        f"- **Grid: the outcome holds, the amounts do not converge.** At {lo:.0f} m/s the ball is stopped on every "
        f"grid from {pts[0]} x {pts[0]} to {pts[-1]} x {pts[-1]}; at {hi:.0f} m/s it goes through on every grid. "
        f"But the residual speed at {hi:.0f} m/s ({residuals} m/s on "
        f"{grids} points), the plastic work ({g_hi[0]['plastic_work']:.0f} to "
        f"{g_hi[-1]['plastic_work']:.0f} J) and the number of broken joints ({g_hi[0]['broken_joints']:.0f} to "
        f"{g_hi[-1]['broken_joints']:.0f}) move with the grid: fracture localises in the row of joints it starts "
        f"in, whose size is the spacing, and the element spheres the ball touches shrink with it. This is the "
        f"paper's model as it stands (a strain criterion without a length scale); compare impact results only "
        f"between runs on the same grid, and treat perforation/no-perforation as the robust answer. The "
        f"ballistic limit holds its bracket as well: the large-deflection study's searches in small mode "
        f"({{doc}}`large_deflection`) put it at {v[21]:.1f} m/s on 21 x 21 and {v[41]:.1f} m/s on 41 x 41, both "
        f"between 250 and 300 m/s."]


def table(res, which: str) -> list:
    """The study page's table (docs/studies/time_step_and_grid.md, a data block) as Markdown lines,
    from the study's JSON: ``which`` = "time_step" or "grid", one row per run; "findings": the
    page's readings in words (``res`` = this study's JSON and the large-deflection study's)."""
    if which == "findings":
        return _findings(*res)
    head = ("| speed [m/s] | points a side | dt [s] | outcome | ball v_z at 400 us [m/s] | broken joints "
            "| plastic work [J] | fracture energy [J] | ledger |")
    rows = [head, "|---" * 9 + "|"]
    for r in res[which]:
        rows.append(f"| {r['speed']:.0f} | {r['points']} | {r['dt']:.2g} | {r['outcome']} | {r['final_ball_vz']:+.1f} "
                    f"| {r['broken_joints']:.0f} | {r['plastic_work']:.1f} | {r['fracture_energy']:.1f} "
                    f"| {r['max_energy_error']:.1e} |")
    return rows


def chart(res, folder):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from taichi_dem.io.export import save_figure

    fig, axes = plt.subplots(2, 3, figsize=(13, 7))
    for row, (study, key, xlab) in enumerate((("time_step", "dt", "dt [s] (21 x 21)"),
                                              ("grid", "points", "points a side (dt = 1e-7 s, 5e-8 s at 61)"))):
        for col, (q, ylab) in enumerate((("final_ball_vz", "ball v_z at 400 us [m/s] (< 0: through)"),
                                         ("plastic_work", "plastic work [J]"),
                                         ("broken_joints", "broken joints"))):
            ax = axes[row, col]
            for k, v in enumerate(sorted({r["speed"] for r in res[study]})):
                rows = [r for r in res[study] if r["speed"] == v]
                ax.plot([r[key] for r in rows], [r[q] for r in rows], "o-", color=f"C{k}",
                        label=f"{v:.0f} m/s: " + ", ".join(sorted({r['outcome'] for r in rows})))
            if key == "dt":
                ax.set_xscale("log")
            if q == "final_ball_vz":
                ax.axhline(0.0, color="k", lw=0.8)
            ax.set_xlabel(xlab)
            ax.set_ylabel(ylab)
            ax.grid(alpha=0.3)
            if col == 0:
                ax.legend(fontsize=8)
    axes[0, 1].set_title("(a) smaller time step, same grid: converged", fontsize=10)
    axes[1, 1].set_title("(b) finer grid, same physics: the outcome holds, the amounts move", fontsize=10)
    fig.suptitle("Table 1 ball impact: convergence in time step and grid", fontsize=11)
    fig.tight_layout()
    save_figure(fig, folder, "impact_convergence.png", dpi=100)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer runs")
    ap.add_argument("--out", default=str(ROOT / "outputs" / "impact_convergence"), help="output folder")
    ap.add_argument("--reference", action="store_true",
                    help="also copy the picture and its JSON to outputs/reference/ (the docs'; untouched without it)")
    ap.add_argument("--tables", action="store_true", help="print the docs' tables from the JSON in --out and stop")
    args = ap.parse_args(argv)
    if args.tables:
        import json

        res = json.loads((Path(args.out) / "impact_convergence.json").read_text())
        print("\n\n".join("\n".join(table(res, w)) for w in ("time_step", "grid")))
        return None

    import taichi_dem as td
    from taichi_dem.io.export import prepare_out_dir, provenance, write_json

    t0 = time.perf_counter()
    folder = prepare_out_dir(args.out, overwrite=True)
    td.init("cpu")
    speeds = (200.0, 400.0)
    dts = (1e-7, 5e-8) if args.quick else (1e-7, 5e-8, 2.5e-8)
    grids = (21, 41) if args.quick else (21, 31, 41, 61)
    res = {"time_step": [], "grid": []}
    # every run of the study in one Ensemble: the runs of one grid step together
    specs = [(v, dt, 21) for v in speeds for dt in dts]
    specs += [(v, 1e-7 if n < 61 else 5e-8, n) for v in speeds for n in grids if n != 21]
    rows = dict(zip(specs, impact_runs(specs)))
    for v in speeds:
        for dt in dts:
            res["time_step"].append(rows[(v, dt, 21)])
        for n in grids:
            res["grid"].append(rows[(v, 1e-7 if n < 61 else 5e-8, n)])
    for study in ("time_step", "grid"):
        for r in res[study]:
            print(f"({study}) {r['speed']:.0f} m/s, {r['points']} x {r['points']}, dt {r['dt']:.1e} s: {r['outcome']}, "
                  f"ball v_z {r['final_ball_vz']:+.1f} m/s, first fracture {r['first_fracture_us']} us, "
                  f"{r['broken_joints']:.0f} broken joints, plastic work {r['plastic_work']:.1f} J, "
                  f"fracture {r['fracture_energy']:.1f} J, ledger {r['max_energy_error']:.1e}", flush=True)
    res["wall_time_s"] = time.perf_counter() - t0
    res["provenance"] = provenance(ROOT)
    write_json(folder, "impact_convergence.json", res)
    chart(res, folder)
    if args.reference:
        from taichi_dem.studies.scenes._common import copy_to_reference

        copy_to_reference([folder / "impact_convergence.png", folder / "impact_convergence.json"],
                          ROOT / "outputs" / "reference")
    print(f"wrote {folder}/impact_convergence.png, impact_convergence.json in {res['wall_time_s']:.0f} s")
    return res


if __name__ == "__main__":
    main()
