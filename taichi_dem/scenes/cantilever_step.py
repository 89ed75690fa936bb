"""Paper Fig. 7: clamped-free beam, unit step load at the free tip, against the exact modal
solution (Euler-Bernoulli, FORMULATION.md section 5).

Dimensionless results: w* = w E I / (P L^3), t* = t sqrt(E I / (rho A L^4)). Any consistent
units give the same curves; we use an aluminium strip L = 1 m, 10 mm x 10 mm.
"""
from __future__ import annotations

import numpy as np

from . import _common as C

NAME = "cantilever_step"
DESCRIPTION = "Cantilever beam under a tip step load (paper Fig. 7) against the exact modal solution"
DEFAULT_OUT = "outputs/cantilever_step"

E, RHO, L, B, H, P = 71.6e9, 2700.0, 1.0, 0.01, 0.01, 1.0


def beam(n: int):
    import taichi_dem as td

    mat = td.Material(young=E, density=RHO)
    return td.Plate(size=(L, B), shape=(n, 1), thickness=H, material=mat,
                    edges={"x0": "clamped", "x1": "free"})


def simulate(n: int, periods: float = 2.0, *, frames: int = 0, out_dir=None, progress=None, samples=1000,
             overwrite: bool = False, **sim_kwargs):
    """Run the beam with n points; return (t*, w*, exact w*, result, sim)."""
    import taichi_dem as td
    from taichi_dem import exact

    inertia, area = B * H**3 / 12.0, B * H
    sim = td.Simulation(beam(n), loads=[td.PointLoad(at=(L, 0.5 * B), force=P)], **sim_kwargs)
    t_end = periods * exact.cantilever_first_period(E, inertia, RHO, area, L)
    res = sim.run(t_end, probes={"tip": (L, 0.5 * B)}, frames=frames, out_dir=out_dir, progress=progress,
                  samples=samples, overwrite=overwrite)
    w_ref = exact.cantilever_tip_step(res.t, E=E, I=inertia, rho=RHO, A=area, L=L, P=P)
    scale = E * inertia / (P * L**3)
    tstar = res.t * np.sqrt(E * inertia / (RHO * area * L**4))
    return tstar, res.probes["tip"] * scale, w_ref * scale, res, sim


def run(out=DEFAULT_OUT, frames: int = 20, arch: str = "cpu", resolutions=(11, 21, 81), keep: bool = False,
        progress=None) -> dict:
    import taichi_dem as td

    td.init(arch)
    folder = C.out_dir(out, keep)
    plt = C.pyplot()
    fig, ax = plt.subplots(figsize=(7, 4))
    summary = {"scene": NAME, "runs": []}
    ref_plotted = False
    for n in resolutions:
        tstar, wstar, wref, res, sim = simulate(n, frames=frames, out_dir=folder / f"n{n}" if frames else None,
                                                progress=progress, overwrite=not keep)
        err = C.max_rel_error(wstar, wref)
        res.to_csv(C.output_path(folder, f"cantilever_n{n}.csv"))
        summary["runs"].append({"points": n, "max_error": err, "peak_w_star": float(wstar.max()),
                                "steps": res.info["steps"], "dt": sim.dt, "wall_time_s": res.info["wall_time_s"],
                                "energy_error": float(np.abs(res.series["energy_error"]).max())})
        if not ref_plotted:
            ax.plot(tstar, wref, "k-", lw=2.5, alpha=0.35, label="exact (modal, Euler-Bernoulli)")
            ref_plotted = True
        ax.plot(tstar, wstar, lw=1.2, label=f"DEM, {n} points (max error {100 * err:.2f} %)")
        sim.close()
    ax.axhline(1.0 / 3.0, color="gray", ls=":", lw=1, label="static P L^3/(3EI)")
    ax.set_xlabel("t* = t sqrt(EI / (rho A L^4))")
    ax.set_ylabel("tip deflection w* = w EI / (P L^3)")
    ax.set_title("Cantilever, tip step load (paper Fig. 7)")
    ax.legend(fontsize=8, loc="lower right")
    C.save_figure(fig, folder, "cantilever_step.png")
    peaks = [r["peak_w_star"] for r in summary["runs"]]
    summary["paper_remark_reproduced"] = bool(all(np.diff(peaks) > 0))
    return summary


def report(summary: dict) -> str:
    lines = [f"{NAME}: max error of the tip deflection against the exact solution (relative to its peak)"]
    for r in summary["runs"]:
        lines.append(f"  {r['points']:4d} points: max error {100 * r['max_error']:6.3f} %   peak w* "
                     f"{r['peak_w_star']:.5f}   {r['steps']} steps, dt = {r['dt']:.3g} s, "
                     f"energy balance {r['energy_error']:.1e}")
    lines.append("  paper's remark (fewer elements -> smaller amplitude): "
                 + ("reproduced" if summary["paper_remark_reproduced"] else
                    "NOT reproduced: with fewer points this model is softer (larger amplitude)"))
    return "\n".join(lines)


def main(argv=None):
    args = C.parser(NAME, DESCRIPTION, DEFAULT_OUT, 20).parse_args(argv)
    summary = run(args.out, args.frames, args.arch, keep=args.keep, progress=False if args.no_progress else None)
    print(report(summary))
    return summary
