"""The paper's Table 1 impact with and without membrane action.

    python scenarios/large_deflection_study.py            # both parts (~30-40 min on 2 cores)
    python scenarios/large_deflection_study.py impact     # part 1 only (~1 min)
    python scenarios/large_deflection_study.py --quick    # 11 / 15 points a side, coarse tolerance

impact   Table 1 at 200 m/s, kinematics "small" (the paper's) and "von_karman" side by side:
         centre deflection, the energy split (bending / membrane stored, plastic work, fracture),
         the plastic zone and the broken joints at 160 us, the outcome.
limits   the ballistic limit v_bl of both on 21, 41 and 81 points a side (batched bisection with
         taichi_dem.studies.ballistic.limit, runs kept in a resumable runs.csv): does membrane action make
         v_bl settle with the grid?

Writes ``large_deflection.png``, ``ballistic_kinematics.png`` and ``large_deflection.json`` to
``outputs/large_deflection/`` (--reference copies the pictures to outputs/reference/).
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

KINEMATICS = ("small", "von_karman")
DT = {11: 1e-7, 15: 1e-7, 21: 1e-7, 41: 1e-7, 81: 4e-8}   # the same step for both kinematics
T_END = 800e-6


def make_case(speed, grid=21, kinematics="small"):
    """Table 1 on ``grid`` points a side, time step DT[grid], the given kinematics."""
    from taichi_dem.studies.scenes.ball_impact import table1_case

    return table1_case(speed, shape=(grid, grid), dt=DT[grid], kinematics=kinematics)


def _digits(x, n=6) -> list:
    """A history as a list of floats to n significant digits."""
    return [float(f"{v:.{n}g}") for v in np.asarray(x, dtype=float)]


def impact(grid=21, t_end=320e-6):
    import taichi_dem as td
    from taichi_dem.studies.scenes.ball_impact import outcome

    out = {}
    for kin in KINEMATICS:
        case = make_case(200.0, grid, kin)
        sim = td.Simulation(case.plate, ball=case.ball, dt=case.dt, kinematics=kin)
        c = 0.5 * case.plate.size[0]
        t0 = time.perf_counter()
        near = (c + 2 * case.plate.dx, c)     # two cells from the centre: stays attached
        res = sim.run(t_end, probes={"centre": (c, c), "near": near}, samples=640, snapshots_at=(160e-6,))
        wall = time.perf_counter() - t0
        snap = res.snapshots[min(res.snapshots, key=lambda t: abs(t - 160e-6))]
        s = res.series
        membrane = s["membrane_energy"] if kin == "von_karman" else np.zeros_like(s["elastic_energy"])
        o = outcome(res, sim)
        out[kin] = {    # histories to 6 digits (the JSON is committed: small)
            "t_us": _digits(res.t * 1e6), "centre_w_mm": _digits(res.probes["centre"] * 1e3),
            "near_w_mm": _digits(res.probes["near"] * 1e3),
            "ball_z_mm": _digits(res.ball_position[:, 2] * 1e3),
            "bending_energy": _digits(s["elastic_energy"] - membrane), "membrane_energy": _digits(membrane),
            "plastic_work": _digits(s["plastic_work"]), "fracture_energy": _digits(s["fracture_energy"]),
            "ball_kinetic_energy": _digits(s["ball_kinetic_energy"]),
            "max_energy_error": float(np.max(np.abs(s["energy_error"]))),
            "outcome": o, "wall_s": wall, "dt": sim.dt,
            "yielded_160us": snap["yielded"].astype(int).tolist(),
            "broken_160us": ((~snap["intact_x"]).astype(int) + (~snap["intact_y"]).astype(int)).tolist(),
            "w_160us_mm": [_digits(row) for row in snap["w"] * 1e3],
            "yielded_joints_160us": int(snap["yielded"].sum()),
            "broken_joints_final": int(s["broken_joints"][-1]),
        }
        sim.close()
        print(f"impact {kin:10s}: {o['outcome']:11s} lowest plate point {o['lowest_plate_point'] * 1e3:7.2f} mm, "
              f"plastic work {s['plastic_work'][-1]:6.1f} J, fracture {s['fracture_energy'][-1]:5.1f} J, "
              f"membrane energy (max) {membrane.max():5.2f} J, wall {wall:.1f} s", flush=True)
    return out


def limits(grids, tol, folder):
    from taichi_dem import ballistic

    out = {}
    for n in grids:
        for kin in KINEMATICS:
            t0 = time.perf_counter()
            lim = ballistic.limit(make_case, speeds=(100.0, 600.0), tol=tol, t_end=T_END, per_round=6,
                                  out=folder / "runs.csv", progress=False, grid=n, kinematics=kin)
            wall = time.perf_counter() - t0
            out[f"{kin}/{n}"] = {"grid": n, "kinematics": kin, "v_bl": lim["v_bl"], "bracket": lim["bracket"],
                                 "note": lim["note"], "runs": len(lim["runs"]), "wall_s": wall,
                                 "a": lim["a"], "p": lim["p"]}
            print(f"v_bl {kin:10s} {n:3d} x {n:<3d}: {lim['v_bl']} m/s, bracket {lim['bracket']}, "
                  f"{len(lim['runs'])} runs, {wall:.0f} s{'; ' + lim['note'] if lim['note'] else ''}", flush=True)
    return out


#: the JSON of both parts (outputs/reference/ holds it for the docs' blocks, scenarios/study_pages.py)
DATA = {"impact": "large_deflection.json", "limits": "large_deflection.json",
        "ball_energy": "large_deflection.json",
        # the page's reading of the fracture-rules study's von Karman grid study (the paper's strain rule)
        "grid_study": "fracture_rules.json"}


def table(res: dict, which: str) -> list:
    """The study page's tables (docs/studies/large_deflection.md, data blocks) as Markdown lines,
    from the study's JSON: ``which`` = "impact" (the 200 m/s runs side by side) or "limits" (v_bl
    per grid and kinematics)."""
    names = {"small": "small (paper's)", "von_karman": "von Karman"}
    if which == "ball_energy":
        e0 = {k: res["impact"][k]["ball_kinetic_energy"][0] for k in KINEMATICS}
        if max(e0.values()) - min(e0.values()) > 1e-9 * max(e0.values()):
            raise ValueError(f"the two kinematics' balls start with different energies: {e0}")
        return [f"**Table 1 at 200 m/s on 21 x 21** (the ball brings {e0['small']:.0f} J), both kinematics side "
                f"by side (part `impact`):"]
    if which == "grid_study":
        found = [e for e in res["searches"] if e["kinematics"] == "von_karman" and e["rule"] == "strain"
                 and e.get("section") is None and 41 <= e["grid"] <= 121 and e["v_bl"] is not None]
        v = {e["grid"]: e["v_bl"] for e in found}
        safety = {e.get("safety") for e in found}
        if not v or max(v.values()) >= 200.0 or len(safety) != 1:
            raise ValueError(f"the von Karman grid study no longer stays below 200 m/s from 41 points on, at "
                             f"one step safety: {v}, {safety}")
        return [f"The grid study of the fracture rules ({{doc}}`fracture_rules`) carries the von Karman searches to "
                f"{max(v)} points (at {safety.pop():g} of the critical step): from "
                f"{min(v)} points on they stay within {min(v.values()):.0f}-{max(v.values()):.0f} m/s, below the "
                f"paper's 200 m/s, at which the paper reports the ball through the plate."]
    if which == "impact":
        r = res["impact"]

        def peak(kin, key):
            x = np.array(r[kin][key])
            k = int(np.argmax(x))
            return f"{x[k]:.3g} J at {r[kin]['t_us'][k]:.0f} us"

        def lowest(kin):
            x = np.array(r[kin]["near_w_mm"])
            k = int(np.argmin(x))
            return f"{x[k]:.2f} mm at {r[kin]['t_us'][k]:.0f} us"

        rows = [("outcome at 320 us", lambda k: r[k]["outcome"]["outcome"]),
                ("plastic work at 320 us", lambda k: f"{r[k]['plastic_work'][-1]:.0f} J"),
                ("fracture energy at 320 us", lambda k: f"{r[k]['fracture_energy'][-1]:.3g} J"),
                ("broken joints at 320 us", lambda k: str(r[k]["broken_joints_final"])),
                ("yielded joints at 160 us", lambda k: str(r[k]["yielded_joints_160us"])),
                ("bending energy, largest", lambda k: peak(k, "bending_energy")),
                ("membrane energy, largest", lambda k: peak(k, "membrane_energy") if k == "von_karman" else "-"),
                ("deflection two cells from the centre, lowest", lowest),
                ("ledger closed to (max abs energy_error)", lambda k: f"{r[k]['max_energy_error']:.1e}"),
                ("time step", lambda k: f"{r[k]['dt']:.2g} s")]
        return ["| Table 1 at 200 m/s, 21 x 21 | " + " | ".join(names[k] for k in KINEMATICS) + " |",
                "|---" * (1 + len(KINEMATICS)) + "|"] + \
               [f"| {label} | " + " | ".join(f(k) for k in KINEMATICS) + " |" for label, f in rows]
    lim = res["limits"]
    grids = sorted({v["grid"] for v in lim.values()})

    def cell(kin, n):
        v = lim.get(f"{kin}/{n}")
        if v is None:
            return "not run"
        s = f"{v['v_bl']:.1f}" if v["v_bl"] is not None else "none found"
        from taichi_dem.studies.scenes._common import tidy_note

        note = tidy_note(v["note"])
        return s + (f" ({note})" if note else "") + f"; {v['runs']} runs, {v['wall_s']:.0f} s"
    return ["| points a side | " + " | ".join(f"{names[k]} v_bl [m/s]; runs, search time" for k in KINEMATICS) + " |",
            "|---" * (1 + len(KINEMATICS)) + "|"] + \
           [f"| {n} | " + " | ".join(cell(k, n) for k in KINEMATICS) + " |" for n in grids]


def chart_impact(res, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 4, figsize=(16, 3.8))
    for kin, style in zip(KINEMATICS, ("-", "--")):
        r = res[kin]
        t = np.array(r["t_us"])
        ax[0].plot(t, r["near_w_mm"], style, label=f"{kin}: w two cells from the centre")
        ax[0].plot(t, r["ball_z_mm"], style, lw=0.8, label=f"{kin}: ball centre z")
        ax[1].plot(t, r["plastic_work"], style, color="C0", label=f"{kin}: plastic work")
        ax[1].plot(t, r["fracture_energy"], style, color="C3", label=f"{kin}: fracture")
        ax[1].plot(t, r["bending_energy"], style, color="C2", label=f"{kin}: bending (stored)")
        if kin == "von_karman":
            ax[1].plot(t, r["membrane_energy"], style, color="C4", label=f"{kin}: membrane (stored)")
    ax[0].set_ylim(-15, 15)
    ax[0].set_xlabel("t [us]")
    ax[0].set_ylabel("[mm]")
    ax[0].legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.17), frameon=False)
    ax[0].set_title("deflection and ball, 200 m/s", fontsize=10)
    ax[1].set_xlabel("t [us]")
    ax[1].set_ylabel("[J]")
    ax[1].legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.17), ncol=2, frameon=False)
    ax[1].set_title("energy split", fontsize=10)
    for k, kin in enumerate(KINEMATICS):
        y = np.array(res[kin]["yielded_160us"]) + 2 * (np.array(res[kin]["broken_160us"]) > 0)
        a = ax[2 + k]
        a.imshow(y.T, origin="lower", cmap="magma_r", vmin=0, vmax=3)
        a.set_title(f"{kin}, 160 us: yielded (1) / cracked (3)", fontsize=9)
        a.set_xticks([])
        a.set_yticks([])
    fig.tight_layout()
    _save(fig, path)      # the legends sit below the plots, outside the data


def _save(fig, path):
    """Save atomically (a killed run leaves no half-written picture), legends outside included."""
    import matplotlib.pyplot as plt

    from taichi_dem.io.export import atomic_path

    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=100, bbox_inches="tight")
    plt.close(fig)


def chart_limits(lim, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    for kin, m in zip(KINEMATICS, ("o-", "s--")):
        rows = sorted((v for v in lim.values() if v["kinematics"] == kin and v["v_bl"] is not None),
                      key=lambda v: v["grid"])
        ax.plot([v["grid"] for v in rows], [v["v_bl"] for v in rows], m, label=kin)
    ax.set_xlabel("points a side")
    ax.set_ylabel("ballistic limit v_bl [m/s]")
    ax.set_title("Table 1 plate: v_bl against the grid", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    _save(fig, path)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("parts", nargs="*", choices=["impact", "limits", []], default=[],
                    help="impact, limits (default: both)")
    ap.add_argument("--quick", action="store_true", help="11 and 15 points a side, tolerance 25 m/s")
    ap.add_argument("--out", default=str(ROOT / "outputs" / "large_deflection"))
    ap.add_argument("--reference", action="store_true",
                    help="also copy the pictures of the parts run and the JSON to outputs/reference/ (the docs')")
    ap.add_argument("--tables", action="store_true", help="print the docs' tables from the JSON in --out and stop")
    args = ap.parse_args(argv)
    if args.tables:
        res = json.loads((Path(args.out) / "large_deflection.json").read_text())
        for which in ("impact", "limits"):
            if which in res:
                print("\n".join(table(res, which)) + "\n")
        return None
    import taichi_dem as td

    parts = args.parts or ["impact", "limits"]
    td.init()
    folder = Path(args.out)
    folder.mkdir(parents=True, exist_ok=True)
    summary_path = folder / "large_deflection.json"
    summary = json.loads(summary_path.read_text()) if summary_path.exists() else {}
    if "impact" in parts:
        summary["impact"] = impact(grid=11 if args.quick else 21)
        chart_impact(summary["impact"], folder / "large_deflection.png")
    if "limits" in parts:
        grids, tol = ((11, 15), 25.0) if args.quick else ((21, 41, 81), 2.0)
        summary["limits"] = limits(grids, tol, folder)
        chart_limits(summary["limits"], folder / "ballistic_kinematics.png")
    from taichi_dem.io.export import provenance

    summary["provenance"] = provenance(ROOT)    # of this run (the parts kept from an earlier one included)
    tmp = folder / "large_deflection.json.part"
    tmp.write_text(json.dumps(summary))
    tmp.replace(summary_path)
    if args.reference:      # only the pictures of the parts run now
        from taichi_dem.studies.scenes._common import copy_to_reference

        names = (["large_deflection.png"] if "impact" in parts else []) + \
                (["ballistic_kinematics.png"] if "limits" in parts else [])
        copy_to_reference([folder / n for n in names] + [summary_path], ROOT / "outputs" / "reference")
    return summary


if __name__ == "__main__":
    main()
