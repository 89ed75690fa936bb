"""Paper Figs. 8-9: simply supported square plate, unit step point load at the centre, against
the Navier double series (FORMULATION.md section 5).

Dimensionless results: w* = w D / (P a^2), t* = t sqrt(D / (rho h a^4)). We use an aluminium
plate a = 1 m, h = 10 mm; two first-mode periods (t* = 2/pi).
"""
from __future__ import annotations

import numpy as np

from . import _common as C

NAME = "plate_step"
DESCRIPTION = "Simply supported square plate under a centre step load (paper Figs. 8-9) against Navier"
DEFAULT_OUT = "outputs/plate_step"

E, RHO, A, H, P = 71.6e9, 2700.0, 1.0, 0.01, 1.0
SS = {e: "simply_supported" for e in ("x0", "x1", "y0", "y1")}


def plate(n: int, edges=None):
    import taichi_dem as td

    return td.Plate(size=(A, A), shape=(n, n), thickness=H, material=td.Material(young=E, density=RHO),
                    edges=edges or SS)


def simulate(n: int, tstar_end: float = 2.0 / np.pi, *, frames: int = 0, out_dir=None, progress=None,
             samples=600, overwrite: bool = False, **sim_kwargs):
    """Run the n x n plate; return (t*, w*, exact w*, result, sim)."""
    import taichi_dem as td
    from taichi_dem import exact

    p = plate(n)
    D, rho_h = p.rigidity, RHO * H
    c = (0.5 * A, 0.5 * A)
    sim = td.Simulation(p, loads=[td.PointLoad(at=c, force=P)], **sim_kwargs)
    tscale = np.sqrt(D / (rho_h * A**4))
    res = sim.run(tstar_end / tscale, probes={"centre": c}, frames=frames, out_dir=out_dir, progress=progress,
                  samples=samples, overwrite=overwrite)
    w_ref = exact.navier_plate_step(res.t, c[0], c[1], a=A, b=A, D=D, rho_h=rho_h, P=P, x0=c[0], y0=c[1])
    scale = D / (P * A**2)
    return res.t * tscale, res.probes["centre"] * scale, w_ref * scale, res, sim


def run(out=DEFAULT_OUT, frames: int = 20, arch: str = "cpu", resolutions=(11, 21, 81), keep: bool = False,
        progress=None) -> dict:
    import taichi_dem as td

    td.init(arch)
    folder = C.out_dir(out, keep)
    plt = C.pyplot()
    fig, ax = plt.subplots(figsize=(7, 4))
    summary = {"scene": NAME, "runs": []}
    for k, n in enumerate(resolutions):
        tstar, wstar, wref, res, sim = simulate(n, frames=frames, out_dir=folder / f"n{n}" if frames else None,
                                                progress=progress, overwrite=not keep)
        err = C.max_rel_error(wstar, wref)
        res.to_csv(C.output_path(folder, f"plate_n{n}.csv"))
        summary["runs"].append({"points": n, "max_error": err, "peak_w_star": float(wstar.max()),
                                "steps": res.info["steps"], "dt": sim.dt, "wall_time_s": res.info["wall_time_s"],
                                "energy_error": float(np.abs(res.series["energy_error"]).max())})
        if k == 0:
            ax.plot(tstar, wref, "k-", lw=2.5, alpha=0.35, label="exact (Navier series)")
        ax.plot(tstar, wstar, lw=1.2, label=f"DEM, {n} x {n} (max error {100 * err:.2f} %)")
        sim.close()
    ax.axhline(0.01160, color="gray", ls=":", lw=1, label="static 0.01160 P a^2 / D")
    ax.set_xlabel("t* = t sqrt(D / (rho h a^4))")
    ax.set_ylabel("load-point deflection w* = w D / (P a^2)")
    ax.set_title("Simply supported square plate, centre step load (paper Fig. 8)")
    ax.legend(fontsize=8, loc="lower right")
    C.save_figure(fig, folder, "plate_step.png")
    peaks = [r["peak_w_star"] for r in summary["runs"]]
    summary["paper_remark_reproduced"] = bool(all(np.diff(peaks) > 0))
    return summary


def report(summary: dict) -> str:
    lines = [f"{NAME}: max error of the load-point deflection against Navier (relative to its peak)"]
    for r in summary["runs"]:
        lines.append(f"  {r['points']:3d} x {r['points']:<3d}: max error {100 * r['max_error']:6.3f} %   peak w* "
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
