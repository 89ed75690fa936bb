"""Does the ballistic limit converge with the grid when fracture has a length in metres? The Table 1
impact (joint fracture, Hertz contact, ball at the centre node) with the paper's strain rule
averaged over a length (Material.fracture_length = l: a joint breaks where its surface strain,
averaged over the joints within l with a weight that falls from 1 to 0 at l, reaches eps_d = 0.09):

  - v_bl by batched bisection to +-tol m/s on each grid (runs continued until decided, t_end 600 us,
    up to 10 t_end; dt automatic, 0.9 of the critical step, as the paper's-rule study uses), with
    membrane action (von Karman, resultant links: the paper's joints beside axial links) and in
    small mode; at the lowest perforating speed the fracture energy, plastic work and broken joints;
  - the successive differences, and where they shrink, the limit extrapolated from the three
    finest grids (Richardson, the order observed) with its uncertainty (Roache's grid convergence
    index, safety factor 1.25);
  - v_bl against l on one grid (--lengths).

    python scenarios/fracture_length.py                     # both kinematics, l = 6 mm (the plate's
                                                            # thickness): von Karman 21..161, small 21..121
    python scenarios/fracture_length.py --kinematics von_karman_resultant --grids 21 41 81
    python scenarios/fracture_length.py --kinematics von_karman_resultant --grids 81 --lengths 0.003 0.012
    python scenarios/fracture_length.py --quick             # 9 and 13 points, tol 25 m/s (< 1 min)
    python scenarios/fracture_length.py --tables            # the docs' blocks from --out's JSON

Writes outputs/fracture_length/fracture_length.json (updated after every search; a rerun reuses the
runs in runs.csv) and fracture_length.png; --reference copies both to outputs/reference/.
"""
from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import taichi_dem as td
from taichi_dem import ballistic
from taichi_dem.studies.scenes.ball_impact import TABLE1, table1_case

LENGTH = TABLE1["thickness"]   # l = h = 6 mm
KINEMATICS_OF = {"small": dict(kinematics="small"),
                 "von_karman_resultant": dict(kinematics="von_karman", section="resultant")}
LABELS = {"small": "small deflections", "von_karman_resultant": "membrane action (resultant links)"}
GRIDS = {"von_karman_resultant": [21, 41, 61, 81, 121, 161], "small": [21, 41, 61, 81, 121]}
SAFETY = 0.9
PER_ROUND = 8
T_END = 600e-6
GCI_SAFETY = 1.25   # Roache's factor for a grid convergence index from three grids
MIN_ORDER, MAX_GCI = 0.5, 0.1   # an extrapolation is given only at an order >= 0.5 and a GCI <= 10 % of it

# the JSON of each data block of the study page (scenarios/study_pages.py): this study's, and the
# paper's rule's searches (scenarios/fracture_rules.py) beside it
DATA = {"setup": "fracture_length.json", "lengths": "fracture_length.json",
        "convergence": ("fracture_length.json", "fracture_rules.json"),
        "findings": ("fracture_length.json", "fracture_rules.json")}
PAPER_RULE = {"small": "small", "von_karman_resultant": "von_karman_resultant"}   # fracture_rules' kinematics


def make_case(speed: float, grid: int, kinematics: str, length: float, safety: float = SAFETY):
    """The Table 1 impact at ``speed`` on ``grid`` points a side, fracture on the strain averaged
    over ``length`` [m] (0: the paper's rule itself), dt ``safety`` times the critical step."""
    return table1_case(speed, shape=(grid, grid), dt=None, safety=safety, fracture_length=length or None,
                       **KINEMATICS_OF[kinematics])


def _at_limit(lim: dict, grid: int) -> dict:
    """What the lowest perforating run of a search measured."""
    runs = sorted((r for r in lim["runs"] if r.get("outcome") == "perforation"), key=lambda r: r["speed"])
    if not runs:
        return {}
    r = runs[0]
    return {k: r.get(k) for k in ("speed", "fracture_energy", "plastic_work", "broken_joints", "residual_speed")}


def run(plan: dict, lengths, tol: float, out: Path, t_end: float = T_END, study_length: float = LENGTH) -> dict:
    """The searches of ``plan`` ({kinematics: grids}) for each of ``lengths``, added to (or
    replacing the same ones in) out/fracture_length.json; ``study_length``: the l whose grid
    sequence the tables read."""
    out.mkdir(parents=True, exist_ok=True)
    known = out / "fracture_length.json"
    res = json.loads(known.read_text()) if known.exists() else {}
    res.update({"length_m": float(study_length), "tol": tol, "t_end": t_end, "max_t_end": 10 * t_end, "safety": SAFETY,
                "fracture_strain": TABLE1["fracture_strain"]})
    res.setdefault("searches", [])
    for kin, grids in plan.items():
        for n in grids:
            for length in lengths:
                t0 = time.perf_counter()
                try:
                    lim = ballistic.limit(make_case, speeds=(50.0, 900.0), tol=tol, t_end=t_end, per_round=PER_ROUND,
                                          out=out / "runs.csv", progress=False, grid=n, kinematics=kin,
                                          length=float(length))
                except ValueError as exc:   # a run of the search failed (e.g. it went unstable): say so
                    lim = {"v_bl": None, "bracket": None, "note": f"search stopped: {exc}", "runs": []}
                entry = {"kinematics": kin, "grid": n, "length": float(length), "v_bl": lim["v_bl"],
                         "bracket": lim["bracket"], "note": lim["note"], "seconds": time.perf_counter() - t0,
                         "at_limit": _at_limit(lim, n)}
                res["searches"] = [e for e in res["searches"] if (e["kinematics"], e["grid"], e["length"])
                                   != (kin, n, float(length))] + [entry]
                print(f"{kin:21s} {n:3d} l={1e3 * length:g} mm  v_bl {entry['v_bl']} {entry['bracket']} "
                      f"({entry['seconds']:.0f} s) {entry['at_limit']} {lim['note'] or ''}", flush=True)
                _write(out, res)
    return res


def _write(out: Path, data: dict):
    from taichi_dem.io.export import provenance, write_json

    write_json(out, "fracture_length.json", {**data, "provenance": provenance(Path(__file__).resolve().parents[1])})


# ----------------------------------------------------------------------------- readings
def rows(res: dict, kinematics: str, length: float = None) -> list:
    """The decided searches of ``kinematics`` at ``length`` (default: the study's l), by grid."""
    length = res["length_m"] if length is None else length
    return sorted((e for e in res["searches"] if e["kinematics"] == kinematics and e["v_bl"] is not None
                   and abs(e["length"] - length) < 1e-12), key=lambda e: e["grid"])


def _v(e: dict) -> float:
    """v_bl as the tables print it (0.1 m/s): the page's differences are those of the printed values."""
    return float(f"{e['v_bl']:.1f}")


def spacing(grid: int) -> float:
    return TABLE1["size"] / (grid - 1)


def extrapolate(three: list) -> dict:
    """Richardson extrapolation of v_bl from three grids (coarse to fine), v(h) = v0 + C h^p with
    the order p observed (solved for the grids' own ratios), and Roache's grid convergence index of
    the finest grid, GCI = 1.25 |v2 - v3| / (r^p - 1), as the uncertainty of v0. None where the
    two differences do not have one sign and shrink (no asymptotic range shown)."""
    from scipy.optimize import brentq

    h = [spacing(e["grid"]) for e in three]
    v = [e["v_bl"] for e in three]
    d1, d2 = v[1] - v[0], v[2] - v[1]
    if d1 * d2 <= 0 or abs(d2) >= abs(d1):
        return None
    r1, r2 = h[0] / h[1], h[1] / h[2]

    def f(p):   # (v1 - v0) / (v2 - v1) = r1^p (r2^p - 1) / (r1^p - 1) ... written for v(h) = v0 + C h^p
        return (h[0] ** p - h[1] ** p) / (h[1] ** p - h[2] ** p) - d1 / d2

    try:
        p = brentq(f, 0.05, 12.0)
    except ValueError:
        return None
    c = d2 / (h[2] ** p - h[1] ** p)
    v0 = v[2] - c * h[2] ** p
    gci = GCI_SAFETY * abs(d2) / (r2 ** p - 1.0)
    return {"order": p, "v0": v0, "gci": gci, "grids": [e["grid"] for e in three]}


def _settled(rs: list, width: float):
    """(index of the first grid from which every v_bl lies within ``width`` of the others, that
    spread) where that holds for the last three grids or more, else None."""
    for k in range(len(rs) - 2):
        vals = [_v(e) for e in rs[k:]]
        if max(vals) - min(vals) <= width + 1e-9:
            return k, max(vals) - min(vals)
    return None


def table(res, which: str) -> list:
    """The study page's data block ``which`` as Markdown lines, from the JSON (and, where DATA
    names two files, fracture_rules.json's searches beside this study's)."""
    return globals()[f"_block_{which}"](res)


def _paper_rule(fl: dict, fr: dict, kin: str) -> dict:
    """{grid: search} of the paper's rule on ``kin``: the fracture-rules study's, and this study's
    own (l = 0) on grids that study has not run."""
    got = {e["grid"]: e for e in fr["searches"] if e["kinematics"] == PAPER_RULE[kin] and e["rule"] == "strain"
           and e["v_bl"] is not None}
    for e in rows(fl, kin, 0.0):
        got.setdefault(e["grid"], e)
    return got


def _block_setup(res: dict) -> list:
    from taichi_dem.studies.scenes._common import prose

    grids = {k: [e["grid"] for e in rows(res, k)] for k in KINEMATICS_OF}
    width = max(e["bracket"][1] - e["bracket"][0] for e in res["searches"] if e["bracket"])
    return prose(
        f"The Table 1 impact (a {1e3 * TABLE1['size']:.0f} mm aluminium plate {1e3 * TABLE1['thickness']:g} mm thick, "
        f"simply supported; a {1e3 * TABLE1['ball_radius']:.0f} mm ball of {1e3 * TABLE1['ball_mass']:.1f} g at its "
        f"centre) with the paper's strain $\\varepsilon_d = {res['fracture_strain']:g}$ averaged over "
        f"$l = {1e3 * res['length_m']:g}$ mm (`Material(fracture_length=l)`, see the model): v_bl by batched "
        f"bisection ({PER_ROUND} speeds a round, to a bracket of at most {2 * res['tol']:g} m/s: {width:.1f} m/s "
        f"here), runs continued until decided ({res['t_end'] * 1e6:.0f} us, up to {res['max_t_end'] * 1e3:.0f} ms), "
        f"dt {res['safety']:g} of the critical step on every grid, with membrane action (von Karman, resultant links) "
        f"on {', '.join(map(str, grids['von_karman_resultant']))} points and in small mode on "
        f"{', '.join(map(str, grids['small'])) or 'none'}. The paper's rule, beside it, is the fracture-rules study's, "
        "and this study's own search with l = 0 on a grid that study has not run. "
        "Data: `outputs/reference/fracture_length.json` (`python scenarios/fracture_length.py --reference`), picture:")


def _odd(e: dict) -> str:
    """" (a)" where a search's bracket sits under a perforation with a stopped run above it."""
    return " (a)" if e.get("note") and "not monotone" in e["note"] else ""


def _block_convergence(res) -> list:
    from taichi_dem.studies.scenes._common import joules

    fl, fr = res
    lines = []
    for kin in ("von_karman_resultant", "small"):
        rs = rows(fl, kin)
        if not rs:
            continue
        paper = _paper_rule(fl, fr, kin)
        lines += [f"{LABELS[kin].capitalize()}:", "",
                  "| points | dx [mm] | v_bl [m/s] | difference [m/s] | fracture energy / plastic work / broken joints "
                  "at the limit | search [s] | paper's rule v_bl [m/s] |", "|---|---|---|---|---|---|---|"]
        prev = None
        for e in rs:
            a = e["at_limit"]
            diff = "" if prev is None else f"{_v(e) - _v(prev):+.1f}"
            p = paper.get(e["grid"])
            lines.append(f"| {e['grid']} | {1e3 * spacing(e['grid']):.2f} | {_v(e):.1f}{_odd(e)} | {diff} | "
                         f"{joules(a['fracture_energy'])} J / {joules(a['plastic_work'])} J / {a['broken_joints']} | "
                         f"{e['seconds']:.0f} | {'not run' if p is None else f'{_v(p):.1f}' + _odd(p)} |")
            prev = e
        lines.append("")
    return lines[:-1]


def _block_lengths(res: dict) -> list:
    by_grid = {}
    for e in res["searches"]:
        if e["v_bl"] is not None:
            by_grid.setdefault((e["kinematics"], e["grid"]), []).append(e)
    lines = ["| kinematics | points | l [mm] | l / dx | v_bl [m/s] | fracture energy / plastic work at the limit |",
             "|---|---|---|---|---|---|"]
    said = []
    for (kin, n), es in sorted(by_grid.items()):
        es = [e for e in es if e["length"] > 0]
        if len({e["length"] for e in es}) < 2:
            continue
        for e in sorted(es, key=lambda e: e["length"]):
            a = e["at_limit"]
            lines.append(f"| {LABELS[kin]} | {n} | {1e3 * e['length']:g} | {e['length'] / spacing(n):.1f} | {_v(e):.1f} | "
                         f"{a['fracture_energy']:.1f} J / {a['plastic_work']:.0f} J |")
        es = sorted(es, key=lambda e: e["length"])
        steps = [(a, b) for a, b in zip(es, es[1:])]
        rises = all(_v(b) > _v(a) for a, b in steps)
        said.append(f"On {n} points ({LABELS[kin]}) v_bl {'rises' if rises else 'does not rise steadily'} with l: "
                    + "; ".join(f"from {1e3 * a['length']:g} to {1e3 * b['length']:g} mm by {_v(b) - _v(a):+.1f} m/s "
                                f"({100 * (_v(b) / _v(a) - 1):+.0f} %), the plastic work at the limit by "
                                f"{100 * (b['at_limit']['plastic_work'] / a['at_limit']['plastic_work'] - 1):+.0f} %"
                                for a, b in steps) + ".")
    if said:
        from taichi_dem.studies.scenes._common import prose

        lines += [""] + prose(" ".join(said))
    return lines


def _block_findings(res) -> list:
    from taichi_dem.studies.scenes._common import prose

    fl, fr = res
    lines = []
    for kin in ("von_karman_resultant", "small"):
        rs = rows(fl, kin)
        if len(rs) < 2:
            continue
        d = [_v(b) - _v(a) for a, b in zip(rs, rs[1:])]
        fin = rs[-2:]
        rel = abs(_v(fin[1]) - _v(fin[0])) / _v(fin[1])
        ex = extrapolate(rs[-3:]) if len(rs) >= 3 else None
        paper = sorted(_paper_rule(fl, fr, kin).values(), key=lambda e: e["grid"])   # (before the text reads it)
        pd = [_v(b) - _v(a) for a, b in zip(paper, paper[1:])]
        ef = [e["at_limit"]["fracture_energy"] for e in rs]
        wp = [e["at_limit"]["plastic_work"] for e in rs]
        text = (f"**{LABELS[kin].capitalize()}:** v_bl {', '.join(f'{_v(e):.1f}' for e in rs)} m/s on "
                f"{', '.join(str(e['grid']) for e in rs)} points, successive differences "
                f"{', '.join(f'{x:+.1f}' for x in d)} m/s; the two finest grids ({fin[0]['grid']}, {fin[1]['grid']}) "
                f"differ by {100 * rel:.1f} %. ")
        settled = _settled(rs, 2 * fl["tol"])
        if settled is not None:
            k, spread = settled
            text += (f"From {rs[k]['grid']} points on v_bl stays within {spread:.1f} m/s, the width of the search's "
                     f"bracket (at most {2 * fl['tol']:g} m/s): the grids agree to the search's resolution. ")
        else:   # the band from the second grid on, against the paper's rule's on the same grids
            band = rs[1:]
            lo, hi = min(_v(e) for e in band), max(_v(e) for e in band)
            mid = 0.5 * (lo + hi)
            pb = [p for p in paper if band[0]["grid"] <= p["grid"] <= band[-1]["grid"]]
            text += (f"From {band[0]['grid']} to {band[-1]['grid']} points it spans {lo:.1f}-{hi:.1f} m/s "
                     f"(+-{50 * (hi - lo) / mid:.1f} % around {mid:.1f})")
            if len(pb) >= 2:
                plo, phi = min(_v(e) for e in pb), max(_v(e) for e in pb)
                text += (f", where the paper's rule on the same grids spans {plo:.1f}-{phi:.1f} m/s "
                         f"(+-{50 * (phi - plo) / (0.5 * (plo + phi)):.1f} %)")
            text += ". "
        if ex is None:
            text += "Their differences do not shrink steadily in one sense, so no extrapolated value is given. "
        elif not meaningful(ex):
            text += (f"The last two differences shrink, but at an observed order of {ex['order']:.1f}: too slowly "
                     "for an extrapolated value to mean anything. ")
        else:
            text += (f"The three finest extrapolate (Richardson, observed order {ex['order']:.1f}) to "
                     f"{ex['v0']:.1f} +- {ex['gci']:.1f} m/s (grid convergence index). ")
        wp = wp[1:]
        text += (f"At the limit the plastic work is {min(wp):.0f}-{max(wp):.0f} J from {rs[1]['grid']} points on and the fracture energy "
                 f"{max(ef):.0f} -> {min(ef):.0f} J (what the broken joints held when they broke: it falls with dx, "
                 f"the crack being one joint wide). The paper's rule on the same kinematics: "
                 f"{', '.join(f'{_v(e):.1f}' for e in paper)} m/s on {', '.join(str(e['grid']) for e in paper)} "
                 f"points (differences {', '.join(f'{x:+.1f}' for x in pd)}).")
        lines += prose(text, bullet=True)
    return lines


# ----------------------------------------------------------------------------- picture
def meaningful(ex):
    """An extrapolation worth giving: an observed order of MIN_ORDER or more and a grid convergence
    index of at most MAX_GCI of the value."""
    return ex is not None and ex["order"] >= MIN_ORDER and ex["gci"] <= MAX_GCI * abs(ex["v0"])


def chart(res: dict, out: Path, paper: dict = None):
    from taichi_dem.studies.scenes._common import pyplot, save_figure

    plt = pyplot()
    fig, axes = plt.subplots(1, 4, figsize=(18, 4.2))
    for ax, kin, c in ((axes[0], "von_karman_resultant", "C2"), (axes[1], "small", "C0")):
        rs = rows(res, kin)
        if not rs:
            continue
        n = [e["grid"] for e in rs]
        ax.plot(n, [e["v_bl"] for e in rs], "-o", color=c, label=f"l = {1e3 * res['length_m']:g} mm")
        if paper:
            pr = sorted(_paper_rule(res, paper, kin).values(), key=lambda e: e["grid"])
            ax.plot([e["grid"] for e in pr], [e["v_bl"] for e in pr], ":x", color="0.4", label="paper's rule")
        ex = extrapolate(rs[-3:]) if len(rs) >= 3 else None
        if meaningful(ex):
            ax.errorbar([n[-1] * 1.08], [ex["v0"]], yerr=[ex["gci"]], fmt="s", color=c, capsize=3,
                        label="extrapolated (GCI)")
        ax.set(xlabel="points a side", ylabel="ballistic limit v_bl [m/s]",
               title=f"{LABELS[kin]} (+-{res['tol']:g} m/s)")
        a = [e["at_limit"] for e in rs]
        axes[2].plot(n, [x.get("plastic_work") or math.nan for x in a], "-o", color=c, label=f"plastic work, {kin}")
        axes[2].plot(n, [x.get("fracture_energy") or math.nan for x in a], "--s", color=c, label=f"fracture energy, {kin}")
    for kin, c in (("von_karman_resultant", "C2"), ("small", "C0")):
        for n in sorted({e["grid"] for e in res["searches"] if e["kinematics"] == kin}):
            es = sorted((e for e in res["searches"] if (e["kinematics"], e["grid"]) == (kin, n) and e["v_bl"] is not None
                         and e["length"] > 0), key=lambda e: e["length"])
            if len(es) >= 2:
                axes[3].plot([1e3 * e["length"] for e in es], [e["v_bl"] for e in es], "-o", color=c,
                             label=f"{LABELS[kin]}, {n} points")
    axes[2].set(xlabel="points a side", ylabel="energy [J]", title="at the lowest perforating speed")
    axes[3].set(xlabel="fracture length l [mm]", ylabel="v_bl [m/s]", title="v_bl against l")
    for ax in axes:
        ax.grid(alpha=0.3)
        if ax.has_data():
            ax.legend(fontsize=7)
    fig.suptitle(f"Table 1 impact, fracture on the strain averaged over l (eps_d = {res['fracture_strain']:g})")
    fig.tight_layout()
    save_figure(fig, out, "fracture_length.png")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--kinematics", choices=(*KINEMATICS_OF, "both"), default="both")
    ap.add_argument("--grids", type=int, nargs="+", help="points a side (default: von Karman 21 41 61 81 121 161, "
                                                         "small 21 41 61 81 121)")
    ap.add_argument("--lengths", type=float, nargs="+", default=None, metavar="L",
                    help=f"fracture lengths l [m] (default: {LENGTH:g}, the plate's thickness; 0: the paper's "
                         f"rule, for a grid the fracture-rules study has not run)")
    ap.add_argument("--tol", type=float, default=1.0)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--tables", action="store_true", help="print the docs' blocks from the JSON in --out and stop")
    ap.add_argument("--out", default=None, help="default outputs/fracture_length (--quick: ..._quick)")
    ap.add_argument("--reference", action="store_true",
                    help="also copy the picture and its JSON to outputs/reference/ (the docs')")
    a = ap.parse_args(argv)
    for g in a.grids or []:
        if g < 5:
            ap.error(f"--grids: {g} points a side is too few (allowed: 5 or more)")
    for length in a.lengths or []:
        if not (math.isfinite(length) and length >= 0):
            ap.error(f"--lengths must be >= 0 m (0: the paper's rule), got {length!r}")
    a.out = a.out or ("outputs/fracture_length_quick" if a.quick else "outputs/fracture_length")
    out = Path(a.out)
    if a.tables:
        res = json.loads((out / "fracture_length.json").read_text())
        ref = Path(__file__).resolve().parents[1] / "outputs" / "reference" / "fracture_rules.json"
        both = (res, json.loads(ref.read_text()))
        print("\n\n".join("\n".join(table(both if isinstance(DATA[k], tuple) else res, k)) for k in DATA))
        return
    from taichi_dem.io.export import register_output

    try:   # before any run: the files this run writes are its own (a copy put there is refused)
        for name in ("fracture_length.json", "fracture_length.png"):
            register_output(out, name)
    except FileExistsError as exc:
        ap.error(str(exc))
    td.init()
    if a.quick:
        plan, tol, lengths = {"von_karman_resultant": [9, 13]}, 25.0, [0.03]
    else:
        plan = {k: a.grids or GRIDS[k] for k in KINEMATICS_OF if a.kinematics in (k, "both")}
        tol, lengths = a.tol, a.lengths or [LENGTH]
    res = run(plan, lengths, tol, out, study_length=lengths[0] if a.quick else LENGTH)
    ref = Path(__file__).resolve().parents[1] / "outputs" / "reference" / "fracture_rules.json"
    chart(res, out, json.loads(ref.read_text()) if ref.is_file() else None)
    if a.reference:
        from taichi_dem.studies.scenes._common import copy_to_reference

        copy_to_reference([out / "fracture_length.png", out / "fracture_length.json"],
                          Path(__file__).resolve().parents[1] / "outputs" / "reference")
    return res


if __name__ == "__main__":
    main()
