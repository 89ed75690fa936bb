"""The two plasticity readings side by side: moment-curvature loops and the N-M interaction.

    python scenarios/section_loops.py

(a) Cyclic bending with growing amplitude (2, 4, 8 kappa_0), no axial force: the layered section
    of von Karman mode (taichi_dem.sim.forces.section, 16 fibres) against the isotropic reading of small mode
    (taichi_dem.sim.forces.plasticity, the joint law of eq. 12 with the grown yield moment). Both follow
    eq. 12 on the first loading; on reversal the fibres yield back after a change of about 2 M0
    (Bauschinger), the isotropic joint only after 2 M_bb(theta_B).
(b) Fully plastic states of proportional (eps, kappa) paths against M/M_p + (N/N_p)^2 = 1.
(c) Bending at a fixed membrane strain (0, 0.5 and 0.9 eps_0): a stretched section yields
    earlier, and as the curvature grows its neutral axis moves to the middle, the axial force
    relaxes and M tends to M_p (a fixed strain, not a fixed force).

Writes ``section_loops.png`` and ``section_loops.json`` to ``outputs/section_loops/`` (the picture
is copied to outputs/reference/ when --reference is given).
"""
import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

E, S0, H, B = 71.6e9, 505e6, 0.006, 1.0     # Table 1's aluminium, per metre of width


#: the theory page's block (docs/theory/large_deflections.md, scenarios/study_pages.py): the loops'
#: plastic work, from the stored result of this script's main (it has no quick form: the quick
#: result tests/test_study_mains.py stores and holds is the full one)
DATA = {"plastic_work": "quick/section_loops.json"}


def table(res, which="plastic_work") -> list:
    """The theory page's reading of the loops: the plastic work of the three cycles in each reading."""
    L = res["loops"]
    layered, iso = L["layered_plastic_work_J_per_m2"], L["isotropic_plastic_work_J_per_m2"]
    if not iso > layered > 0:
        raise ValueError(f"the isotropic joint's loops are no longer the wider: {layered} vs {iso} J/m2")
    return [f"Its loops are wider: the plastic work of the three growing cycles is {layered:.3g} J/m² for the "
            f"section and {iso:.3g} J/m² for the isotropic joint, {100 * (iso / layered - 1):+.0f} %."]


def loops(td):
    from taichi_dem.sim.forces.plasticity import moment_angle_path
    from taichi_dem.sim.forces.section import section_path

    ei = E * B * H**3 / 12
    m0 = B * S0 * H**2 / 6
    k0 = m0 / ei
    seg = []
    last = 0.0
    for amp in (2.0, -2.0, 4.0, -4.0, 8.0, -8.0, 0.0):
        seg.append(np.linspace(last, amp, 400)[1:])
        last = amp
    kappa = np.concatenate([[0.0]] + seg) * k0
    layered = section_path(np.zeros_like(kappa), kappa, young=E, yield_stress=S0, thickness=H, width=B)
    d = 0.006   # a joint of length d: theta = kappa d, k = EI / d
    iso = moment_angle_path(kappa * d, k=ei / d, m0=m0)
    return {"kappa_over_k0": (kappa / k0).tolist(), "layered_M_over_M0": (layered["M"] / m0).tolist(),
            "isotropic_M_over_M0": (iso["moment"] / m0).tolist(),
            "layered_plastic_work_J_per_m2": float(layered["plastic_work"][-1]),
            "isotropic_plastic_work_J_per_m2": float(iso["plastic_work"][-1] / d)}


def interaction(td):
    from taichi_dem.sim.forces.section import section_path

    mp, np_ = 1.5 * B * S0 * H**2 / 6, S0 * B * H
    e0, k0 = S0 / E, 2 * S0 / (E * H)
    pts = []
    for a in np.linspace(np.pi / 4 + 0.02, np.pi / 2, 16):
        t = np.linspace(0, 300, 3001)
        r = section_path(t * np.cos(a) * e0, t * np.sin(a) * k0, young=E, yield_stress=S0, thickness=H, width=B)
        pts.append((float(r["N"][-1] / np_), float(r["M"][-1] / mp)))
    fixed = {}
    for share in (0.0, 0.5, 0.9):
        k = np.linspace(0, 10 * k0, 600)
        eps = np.concatenate([np.linspace(0, share * e0, 50), np.full(k.size, share * e0)])
        kap = np.concatenate([np.zeros(50), k])
        r = section_path(eps, kap, young=E, yield_stress=S0, thickness=H, width=B)
        fixed[str(share)] = {"kappa_over_k0": (kap[50:] / k0).tolist(), "M_over_Mp": (r["M"][50:] / mp).tolist(),
                             "N_over_Np": (r["N"][50:] / np_).tolist()}
    return {"fully_plastic": pts, "fixed_strain": fixed}


def chart(res, out):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(13, 4.0))
    L = res["loops"]
    ax[0].plot(L["kappa_over_k0"], L["isotropic_M_over_M0"], lw=1.2, label="small mode: isotropic joint (eq. 12)")
    ax[0].plot(L["kappa_over_k0"], L["layered_M_over_M0"], lw=1.2, label="von Karman: 16-fibre section")
    ax[0].set_xlabel("curvature / first-yield curvature")
    ax[0].set_ylabel("M / M0")
    ax[0].set_title("(a) cyclic bending, no axial force", fontsize=10)
    ax[0].legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.16), frameon=False)
    ax[0].grid(alpha=0.3)
    n = np.linspace(0, 1, 200)
    ax[1].plot(1 - n**2, n, "k-", lw=1, label="M/Mp + (N/Np)^2 = 1")
    pts = np.array(res["interaction"]["fully_plastic"])
    ax[1].plot(pts[:, 1], pts[:, 0], "o", ms=4, label="section, proportional paths")
    ax[1].set_xlabel("M / M_p")
    ax[1].set_ylabel("N / N_p")
    ax[1].set_title("(b) fully plastic states", fontsize=10)
    ax[1].legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.16), frameon=False)
    ax[1].grid(alpha=0.3)
    for share, f in res["interaction"]["fixed_strain"].items():
        ax[2].plot(f["kappa_over_k0"], f["M_over_Mp"], label=f"eps_m = {share} eps_0")
    ax[2].set_xlabel("curvature / first-yield curvature")
    ax[2].set_ylabel("M / M_p")
    ax[2].set_title("(c) bending at a fixed membrane strain", fontsize=10)
    ax[2].legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.16), frameon=False)
    ax[2].grid(alpha=0.3)
    fig.tight_layout()
    from taichi_dem.io.export import atomic_path

    with atomic_path(out) as tmp:       # the legends sit below the plots, outside the data
        fig.savefig(tmp, dpi=110, bbox_inches="tight")
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "outputs" / "section_loops"))
    ap.add_argument("--reference", action="store_true", help="also copy the picture to outputs/reference/")
    args = ap.parse_args(argv)
    import taichi_dem as td

    td.init()
    from taichi_dem.io.export import provenance

    res = {"loops": loops(td), "interaction": interaction(td), "provenance": provenance(ROOT)}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    tmp = out / "section_loops.json.part"
    tmp.write_text(json.dumps(res))
    tmp.replace(out / "section_loops.json")
    chart(res, out / "section_loops.png")
    if args.reference:
        from taichi_dem.studies.scenes._common import copy_to_reference

        copy_to_reference([out / "section_loops.png"], ROOT / "outputs" / "reference")
    L = res["loops"]
    print(f"plastic work of the loops [J/m^2]: layered {L['layered_plastic_work_J_per_m2']:.1f}, "
          f"isotropic {L['isotropic_plastic_work_J_per_m2']:.1f}")
    return res


if __name__ == "__main__":
    main()
