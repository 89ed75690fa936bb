"""Does the ballistic limit converge with the grid? The Table 1 impact (joint fracture, Hertz
contact) with three fracture rules, on grids of 21 to 81 points a side:

  strain     the paper's: a joint of length dx breaks at theta_d = 2 eps_d dx / h (eps_d = 0.09),
             a rule without a length scale: the energy a broken joint dissipates per unit crack
             area falls with dx;
  toughness  Material(fracture_toughness=G_c): each joint breaks once it has taken G_c per unit
             crack area (its plastic work plus the elastic energy its break releases), the same
             on every grid. G_c is set so that both rules agree on the paper's 21 x 21 grid: in
             small mode the work of a Table 1 joint taken to the paper's theta_d there, with
             membrane action the work per unit volume of a fibre pulled to eps_d = 0.09 times
             the link length (so the two kinematics have their own G_c);
  hinge      both (small mode): a softening hinge, which yields to the paper's angle and then
             softens until it has taken G_c (the same G_c as "toughness"): on 21 x 21 the
             paper's rule itself, on finer grids the same energy per crack area.

For each grid and rule: v_bl by batched bisection to +-tol m/s, runs continued until decided
(t_end 600 us, up to 10 t_end), dt automatic (0.9 of the critical step, contact included, and with
membrane action the stiffening of slopes up to 1: one rule on every grid), and at the lowest perforating speed of the search: the fracture energy, the plastic
work, the broken joints and the crack length they make (broken joints x dx). Both kinematics: the
paper's small deflections, and von Karman (membrane action) where affordable.

    python scenarios/fracture_rules.py                      # small 21..81, von Karman 21..41
                                                            # (about 10 min on 2 cores)
    python scenarios/fracture_rules.py --grids 21 41 --kinematics small
    python scenarios/fracture_rules.py --quick              # 7 and 9 points, tol 25 m/s (< 1 min)
    python scenarios/fracture_rules.py --kinematics von_karman --v50 41 81
                                                            # V50 of the paper's rule, 40 scattered runs each
    python scenarios/fracture_rules.py --kinematics von_karman_resultant --grids 21 41 81 121 161
                                                            # von Karman with resultant links (strain rule)
    python scenarios/fracture_rules.py --kinematics von_karman --grids 161 --rules strain --speeds 180 204 \
        --start-from outputs/reference/fracture_rules.json
                                                            # one fine grid, its first batch inside a known
                                                            # bracket, added to the published searches

Writes outputs/fracture_rules/fracture_rules.json (updated after every search; a rerun reuses the
runs in runs.csv) and fracture_rules.png; --reference copies both to outputs/reference/.
--start-from FILE: where --out has no fracture_rules.json yet, start from FILE's searches (the
script does not overwrite a file it did not write, and says so before any run).
"""
from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import taichi_dem as td
from taichi_dem import ballistic
from taichi_dem.model.structure import critical_angle, joint_law, joint_work
from taichi_dem.studies.scenes.ball_impact import TABLE1, table1_case

RULES = ("strain", "toughness", "hinge")
# "von_karman_resultant": von Karman kinematics with section="resultant" (the paper's joints beside
# axial links that yield in N: about the paper's model's cost, so finer grids are affordable)
RULES_OF = {"small": RULES, "von_karman": ("strain", "toughness"),   # no softening hinge with sections
            "von_karman_resultant": ("strain",), "von_karman_stress_resultant": ("strain",)}
# "von_karman_stress_resultant": the layered sections' points, each on one (N, M) yield surface
KINEMATICS_OF = {"small": dict(kinematics="small"), "von_karman": dict(kinematics="von_karman"),
                 "von_karman_resultant": dict(kinematics="von_karman", section="resultant"),
                 "von_karman_stress_resultant": dict(kinematics="von_karman", section="stress_resultant")}
# dt = SAFETY x the critical step on every grid (the default; with membrane action and a ball the
# critical step includes the stiffening of slopes up to 1, taichi_dem.run.ensemble)
SAFETY = {"small": 0.9, "von_karman": 0.9, "von_karman_resultant": 0.9, "von_karman_stress_resultant": 0.9}
PER_ROUND = 8        # speeds run together in each round of a search
MATCHED_GRID = 21    # G_c is matched to the paper's rule on this grid


def matched_toughness(grid: int = 21, kinematics: str = "small") -> float:
    """G_c [J/m^2] with which the Table 1 plate on ``grid`` points breaks where the paper's rule
    does. Small mode: a joint's work along the backbone up to theta_d = 2 eps_d dx / h, per unit
    crack area. von Karman (section points): the work per unit volume of a fibre pulled to eps_d
    in tension (sigma_0 eps_d - sigma_0^2 / 2E), times the link length dx."""
    h, e, s0, eps_d = TABLE1["thickness"], TABLE1["young"], TABLE1["yield_stress"], TABLE1["fracture_strain"]
    dx = TABLE1["size"] / (grid - 1)
    if kinematics == "von_karman":
        return (s0 * eps_d - s0 * s0 / (2.0 * e)) * dx
    paper = td.Material(young=e, density=TABLE1["density"], yield_stress=s0, fracture_strain=eps_d)
    theta_d = critical_angle(paper, e * h**3 / 12.0, dx, h)
    return joint_work(theta_d, *joint_law(paper, e * h**3 / 12.0, dx, h)) / h


def make_case(speed: float, grid: int, rule: str, kinematics: str, toughness: float, safety: float = 0.9,
              offset_x: float = 0.0, offset_y: float = 0.0, yield_stress=None, fracture_strain=None):
    """The Table 1 impact at ``speed`` on ``grid`` points a side with the fracture ``rule``, dt
    ``safety`` times the critical step; the impact point moved by ``offset_x``, ``offset_y`` [m] and
    the yield stress and fracture strain replaced where given (the scattered runs of V50; the
    fracture strain only with the strain rule)."""
    extra = {"fracture_toughness": toughness} if rule in ("toughness", "hinge") else {}
    if rule == "hinge":
        extra["fracture_strain"] = TABLE1["fracture_strain"]
    elif rule == "strain" and fracture_strain is not None:
        extra["fracture_strain"] = fracture_strain
    return table1_case(speed, shape=(grid, grid), dt=None, safety=safety, **KINEMATICS_OF[kinematics],
                       offset_x=offset_x, offset_y=offset_y, yield_stress=yield_stress, **extra)


# V50 (the speed with 50 % probability of perforation) under the ballistic studies' scatter
SCATTER = ballistic.TABLE1_SCATTER


def run_v50(grids, kinematics: str, runs: int, out: Path, tol: float = 1.0, t_end: float = 600e-6) -> dict:
    """V50 with its 95 % likelihood-ratio interval on each of ``grids`` (paper's strain rule), from
    ``runs`` scattered runs started at that grid's v_bl in fracture_rules.json (searched first if
    it is not there). Adds {"kinematics", "grid", "v50", "ci95", "sigma", "n", "perforated",
    "seconds"} entries to the JSON's "v50" list."""
    if not (out / "fracture_rules.json").exists():
        run({kinematics: [grids[0]]}, tol, out, t_end, rules=("strain",))
    res = json.loads((out / "fracture_rules.json").read_text())
    res.setdefault("v50", [])
    g_c = res["toughness_J_per_m2"].get(kinematics, 0.0)   # (the strain rule does not read it)
    def strain_search(n):
        return next((e for e in res["searches"] if (e["kinematics"], e["grid"], e["rule"]) == (kinematics, n, "strain")
                     and e["v_bl"] is not None), None)

    for n in grids:
        if strain_search(n) is None:
            res["searches"] = run({kinematics: [n]}, tol, out, t_end, rules=("strain",))["searches"]
        t0 = time.perf_counter()
        fixed = {"grid": n, "rule": "strain", "kinematics": kinematics, "toughness": g_c, "safety": SAFETY[kinematics]}
        got = ballistic.scattered_runs(make_case, runs, 0, SCATTER, strain_search(n)["v_bl"], 0.15, fixed, PER_ROUND,
                                       dict(t_end=t_end, out=out / "runs.csv", progress=False))
        try:
            fit = ballistic.v50(got)
        except ValueError as exc:
            fit = {"note": str(exc)}
        halved = [{k: r.get(k) for k in ("speed", "step_halvings", "time_step", "outcome", "residual_speed", "t")}
                  for r in got if not r.get("error") and (r.get("step_halvings") or 0) > 0]
        entry = {"kinematics": kinematics, "grid": n, "scatter": SCATTER, "runs": len(got),
                 "errors": sum(1 for r in got if r.get("error")), "halved": halved,
                 "seconds": time.perf_counter() - t0,
                 **{k: fit.get(k) for k in ("v50", "ci95", "sigma", "n", "perforated", "note")}}
        res["v50"] = [e for e in res["v50"] if (e["kinematics"], e["grid"]) != (kinematics, n)] + [entry]
        print(f"V50 {kinematics} {n}: {entry}", flush=True)
        _write(out, res)
    chart(res, out)
    return res


def _at_limit(lim: dict, grid: int) -> dict:
    """What the lowest perforating run of a search measured."""
    runs = sorted((r for r in lim["runs"] if r.get("outcome") == "perforation"), key=lambda r: r["speed"])
    if not runs:
        return {}
    r = runs[0]
    dx = TABLE1["size"] / (grid - 1)
    return {"speed": r["speed"], "fracture_energy": r.get("fracture_energy"), "plastic_work": r.get("plastic_work"),
            "broken_joints": r.get("broken_joints"), "crack_length": None if r.get("broken_joints") is None
            else float(r["broken_joints"]) * dx, "residual_speed": r.get("residual_speed")}


def run(grids: dict, tol: float, out: Path, t_end: float = 600e-6, rules=None, speeds=(50.0, 900.0)) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    g_cs = {kin: matched_toughness(MATCHED_GRID, kin) for kin in grids if set(RULES_OF[kin]) & {"toughness", "hinge"}}
    res = {"toughness_J_per_m2": g_cs, "tol": tol, "t_end": t_end, "max_t_end": 10 * t_end, "searches": []}
    known = out / "fracture_rules.json"
    if known.exists():   # keep the searches of earlier invocations (other grids or kinematics)
        old = json.loads(known.read_text())
        res["searches"] = [e for e in old.get("searches", []) if e.get("tol") == tol]
        res["toughness_J_per_m2"] = {**old.get("toughness_J_per_m2", {}), **g_cs}
        if old.get("v50"):
            res["v50"] = old["v50"]
    for kin, ns in grids.items():
        for n in ns:
            for rule in (r for r in RULES_OF[kin] if rules is None or r in rules):
                t0 = time.perf_counter()
                try:
                    lim = ballistic.limit(make_case, speeds=tuple(speeds), tol=tol, t_end=t_end, per_round=PER_ROUND,
                                          out=out / "runs.csv", progress=False, grid=n, rule=rule, kinematics=kin,
                                          toughness=g_cs.get(kin, 0.0), safety=SAFETY[kin])
                except ValueError as exc:   # a run of the search failed (e.g. it went unstable): say so
                    lim = {"v_bl": None, "bracket": None, "note": f"search stopped: {exc}", "runs": []}
                entry = {"kinematics": kin, "grid": n, "rule": rule, "tol": tol, "safety": SAFETY[kin],
                         "v_bl": lim["v_bl"], "bracket": lim["bracket"], "note": lim["note"], "seconds": time.perf_counter() - t0, "at_limit": _at_limit(lim, n)}
                res["searches"] = [e for e in res["searches"]
                                   if (e["kinematics"], e["grid"], e["rule"]) != (kin, n, rule)] + [entry]
                print(f"{kin:10s} {n:3d} {rule:9s} v_bl {entry['v_bl']} {entry['bracket']} "
                      f"({entry['seconds']:.0f} s) {entry['at_limit']} {lim['note'] or ''}", flush=True)
                _write(out, res)
    chart(res, out)
    return res


def _v50_rows(res: dict, kinematics: str) -> list:
    """The V50 entries of ``kinematics`` that have a fit, by grid."""
    return sorted((e for e in res.get("v50", []) if e["kinematics"] == kinematics and e.get("v50")),
                  key=lambda e: e["grid"])


LABELS = {"strain": "paper's strain rule", "toughness": "fracture_toughness", "hinge": "softening hinge"}


# the JSON of each data block of the study page (scenarios/study_pages.py): this study's, and for
# the resultant links' introduction the membrane-action speed measurement (the speed page's table)
PROSE = ("setup", "notes", "v50", "resultant_intro", "findings", "search_161")
DATA = {**{k: "fracture_rules.json" for k in (*RULES_OF, *PROSE)},
        "resultant_intro": ("fracture_rules.json", "membrane_rate.json")}


def table(res, kinematics: str) -> list:
    """The study page's data block as Markdown lines, from the study's JSON: for a ``kinematics`` its
    table, per grid and rule "v_bl; E_f J / W_p J / broken joints" at the lowest perforating speed
    (and V50 where run); for one of ``PROSE`` the page's paragraph or list of that name, its numbers
    (differences, ranges, ratios) computed here from the JSON of ``DATA[kinematics]`` (a test holds
    every block to the committed JSON)."""
    if kinematics in PROSE:
        return globals()[f"_prose_{kinematics}"](res)
    from taichi_dem.studies.scenes._common import joules

    rules = RULES_OF[kinematics]
    rows = [e for e in res["searches"] if e["kinematics"] == kinematics]
    lines = ["| points | " + " | ".join(LABELS[r] for r in rules) + " |", "|---|" + "---|" * len(rules)]
    for n in sorted({e["grid"] for e in rows}):
        cells = []
        for r in rules:
            e = next((e for e in rows if (e["grid"], e["rule"]) == (n, r)), None)
            if e is None:
                cells.append("not run")
            elif e["v_bl"] is None:
                cells.append("search stopped")
            else:
                a = e["at_limit"]
                cells.append(f"{e['v_bl']:.1f}{' (a)' if e['note'] and 'not monotone' in e['note'] else ''}; "
                             f"{joules(a['fracture_energy'])} J / {joules(a['plastic_work'])} J / {a['broken_joints']}")
        lines.append(f"| {n} | " + " | ".join(cells) + " |")
    v = _v50_rows(res, kinematics)
    if v:
        lines += ["", "| points | V50 [m/s] | 95 % interval [m/s] | sigma [m/s] | runs (perforated) | "
                      "run again at a smaller step | unstable, left out |", "|---|---|---|---|---|---|---|"]
        lines += [f"| {e['grid']} | {e['v50']:.1f} | {e['ci95'][0]:.1f} - {e['ci95'][1]:.1f} | {e['sigma']:.1f} | "
                  f"{e['n']} ({e['perforated']}) | {len(e['halved']) if 'halved' in e else 'not tried'} | "
                  f"{e['errors']} |" for e in v]
        again = [(e["grid"], h) for e in v for h in e.get("halved", [])]
        if again:
            lines += ["", "Runs that went unstable at the default step and were run again from the start at a "
                          "smaller one (sweep.run's unstable_retries):", ""]
            lines += [f"- {n} points, {h['speed']:.1f} m/s: at 1/{2 ** h['step_halvings']} of the step "
                      f"({h['time_step']:.3g} s), {h['outcome']}"
                      + (f" at {h['residual_speed']:.1f} m/s" if h["outcome"] == "perforation" else "")
                      + f", decided at {h['t'] * 1e6:.0f} us" for n, h in again]
    return lines


def _rows(res: dict, kinematics: str, rule: str = "strain") -> list:
    """The decided searches of ``kinematics`` and ``rule``, by grid."""
    return sorted((e for e in res["searches"] if (e["kinematics"], e["rule"]) == (kinematics, rule)
                   and e["v_bl"] is not None), key=lambda e: e["grid"])


def _one(res: dict, kinematics: str, rule: str, grid: int) -> dict:
    e = next((e for e in _rows(res, kinematics, rule) if e["grid"] == grid), None)
    if e is None:
        raise ValueError(f"the study page reads the {kinematics} {rule} search on {grid} points, which the JSON lacks")
    return e


def _v(e: dict) -> float:
    """v_bl [m/s] as the tables print it (to 0.1 m/s): the page's differences are those of the
    printed values, so that it adds up."""
    return float(f"{e['v_bl']:.1f}")


def _steps(rows: list) -> list:
    return [_v(b) - _v(a) for a, b in zip(rows, rows[1:])]


def _signed(xs) -> str:
    return ", ".join(f"{x:+.1f}" for x in xs)


def _speeds(note: str) -> list:
    """The speeds [m/s] a search's note lists (the first list after "at", in brackets or not)."""
    import re

    m = re.search(r"at [\[(]?(\d+\.?\d*(?:, \d+\.?\d*)*)[\])]? m/s", note or "")
    return [float(x) for x in m.group(1).split(", ")] if m else []


def _prose_setup(res: dict) -> list:
    from taichi_dem.studies.scenes._common import holds, prose

    grid = lambda kin, rule=None: sorted({e["grid"] for e in res["searches"] if e["kinematics"] == kin
                                          and (rule is None or e["rule"] == rule)})
    small, vk_all = grid("small"), min(max(grid("von_karman", r)) for r in RULES_OF["von_karman"])
    steps = {e["safety"] for e in res["searches"]}
    holds(len(steps) == 1, "one dt rule on every grid")
    width = max(e["bracket"][1] - e["bracket"][0] for e in res["searches"] if e["bracket"])
    g = res["toughness_J_per_m2"]
    layered, resultant = max(grid("von_karman", "strain")), max(grid("von_karman_resultant"))
    reach = (f"{layered} with both the layered sections and the resultant links" if layered == resultant else
             f"{layered} with the layered sections and to {resultant} with the resultant links")
    return prose(
        "The study runs the Table 1 impact (joint fracture, Hertz contact, ball at the centre node) with "
        f"each rule on {small[0]} to {small[-1]} points a side (with membrane action to {vk_all}, the paper's "
        f"rule to {reach}): v_bl by batched bisection ({PER_ROUND} speeds a round, to a bracket of at most "
        f"{2 * res['tol']:g} m/s: {width:.1f} m/s here), runs continued until decided ({res['t_end'] * 1e6:.0f} us, "
        f"up to {res['max_t_end'] * 1e3:.0f} ms), dt automatic on every grid ({steps.pop():g} of the critical "
        "step, which includes the contact bound and, with membrane action and a ball, the stiffening of "
        "slopes up to 1), and at the lowest perforating speed the fracture energy, plastic work and broken "
        f"joints. $G_c$ is matched to the paper's rule on {MATCHED_GRID} x {MATCHED_GRID} "
        f"({g['small'] / 1e3:.0f} kJ/m² for the bending joints: a Table 1 joint's work up to $\\theta_d$ there, "
        f"per unit crack area; {g['von_karman'] / 1e3:.0f} kJ/m² for von Karman's section points: a fibre's "
        f"work up to $\\varepsilon_d = {TABLE1['fracture_strain']:g}$ in tension times $\\Delta x$), so every "
        f"rule gives the same {MATCHED_GRID} x {MATCHED_GRID} answer. Data: `outputs/reference/fracture_rules.json` "
        "(the script writes `outputs/fracture_rules/`; `--reference` copies), picture:")


def _prose_notes(res: dict) -> list:
    from taichi_dem.studies.scenes._common import prose

    odd = sorted((e for e in res["searches"] if e["note"] and "not monotone" in e["note"]),
                 key=lambda e: (e["kinematics"] != "small", e["grid"]))
    where = "; ".join(f"{e['grid']} points {e['rule']}"
                      + ("" if e["kinematics"] == "small" else f" ({e['kinematics']})")
                      + f": {min(_speeds(e['note'])):.0f}-{max(_speeds(e['note'])):.0f} m/s" for e in odd)
    n = 121    # the membrane-action grid whose search times the page remarks on
    t = [_one(res, "von_karman", r, n)["seconds"] / 60 for r in ("strain", "toughness")]
    return prose(
        f"(a) not monotone: stopped runs just above the lowest perforation ({where}); v_bl is the bracket "
        f"under that perforation. The {n}-point searches took {t[0]:.0f} min (the paper's rule, beside other "
        f"work) and {t[1]:.0f} min (fracture_toughness, alone).")


def _count(n: int) -> str:
    return {1: "one", 2: "two", 3: "three", 4: "four", 5: "five"}.get(n, str(n))


def _overlap(rows: list) -> bool:
    return max(e["ci95"][0] for e in rows) <= min(e["ci95"][1] for e in rows)


def _prose_v50(res: dict) -> list:
    from taichi_dem.studies.scenes._common import holds, prose

    v = _v50_rows(res, "von_karman")
    holds(_overlap(v), "the grids' V50 intervals overlap")
    holds(all(e["v50"] < _one(res, "von_karman", "strain", e["grid"])["v_bl"] for e in v),
          "V50 lies below the centre-impact v_bl of the same grid")
    sc = {tuple(sorted(e["scatter"].items())) for e in v}
    runs = {e["runs"] for e in v}
    holds(len(sc) == 1 == len(runs), "one scatter and one number of runs on every grid")
    sc, runs = dict(sc.pop()), runs.pop()
    cells = "one cell" if sc["offset"] == 1 else f"{sc['offset']:g} cells"
    return prose(
        "V50 of the paper's rule with membrane action (`python scenarios/fracture_rules.py --kinematics "
        f"von_karman --v50 {' '.join(str(e['grid']) for e in v)}`): {runs} runs per grid under the scatter of "
        f"the ballistic studies (impact point uniform within {cells} around the centre, yield stress cov "
        f"{100 * sc['yield']:.0f} %, fracture strain cov {100 * sc['fracture']:.0f} %), started at the grid's "
        f"v_bl; the 95 % interval is the likelihood ratio's. The {_count(len(v))} grids' intervals overlap, "
        "and V50 lies below the centre-impact v_bl of the same grid (the centre node is a special point of "
        "the grid: the ball lands on a node and the cracks start in the joints around it).")


def _prose_resultant_intro(res) -> list:
    from taichi_dem.studies.scenes._common import prose

    fr, rate = res
    rows, v = _rows(fr, "von_karman_resultant"), _v50_rows(fr, "von_karman_resultant")
    speedup = [r["resultant"]["rate_Mnups"] / r["von_karman"]["rate_Mnups"] for r in rate["rows"]]
    return prose(
        "With membrane action and resultant links (`section=\"resultant\"`: the paper's moment-angle joints "
        "beside axial links that yield in N, no N-M interaction, see the model; the paper's strain rule, the "
        "same dt rule; `python scenarios/fracture_rules.py --kinematics von_karman_resultant --grids "
        f"{' '.join(str(e['grid']) for e in rows)}`; V50 with `--kinematics von_karman_resultant --v50 "
        f"{' '.join(str(e['grid']) for e in v)}`, under the same scatter as above). The model steps at "
        f"{min(speedup):.1f}-{max(speedup):.1f} times the layered sections' rate ({{doc}}`../speed`), so its grid "
        f"study reaches {rows[-1]['grid']} points in about {rows[-1]['seconds'] / 60:.0f} min a search and its "
        f"V50 {v[-1]['grid']} points in {v[-1]['seconds'] / 60:.0f} min:")


def _prose_findings(res: dict) -> list:
    """What this says: the page's list of readings."""
    from taichi_dem.studies.scenes._common import holds, prose

    f = lambda x: f"{x:.1f}"
    joined = lambda xs, fmt="{:.1f}": ", ".join(fmt.format(x) for x in xs)
    lines = []
    # small mode, the paper's rule
    sm = _rows(res, "small")
    k = next(i for i, e in enumerate(sm) if e["grid"] == 41)     # "from 41 on"
    d = _steps(sm)
    ef = [e["at_limit"]["fracture_energy"] for e in sm]
    holds(all(b < a for a, b in zip(ef, ef[1:])), "a fracture energy at the limit that falls with the grid")
    holds(any(x * y < 0 for x, y in zip(d[k:], d[k + 1:])), "differences that change sign")
    wp = [e["at_limit"]["plastic_work"] for e in sm[k:]]
    lines += prose(
        f"**None of the rules converges by {sm[-1]['grid']} points in small mode.** The paper's rule comes closest from "
        f"{sm[k]['grid']} on ({joined(_v(e) for e in sm[k:])} m/s; differences {_signed(d[k:]).replace(', ', ' and ')} "
        f"m/s after {_signed(d[:k]).replace(', ', ' and ')}), but with a fracture energy at the limit that falls "
        f"with the grid ({joined(ef, '{:.0f}')} J): the cracks cost ever less while the plastic work at the limit "
        f"stays at {min(wp):.0f}-{max(wp):.0f} J. No extrapolation is justified from differences that change sign.",
        bullet=True)
    # membrane action, the paper's rule
    vk = _rows(res, "von_karman")
    d = _steps(vk)
    band = [e for e in vk if 41 <= e["grid"] <= 121]
    last = vk[-1]
    lo, hi = min(_v(e) for e in band), max(_v(e) for e in band)
    mid = 0.5 * (lo + hi)
    holds(_v(last) > hi and last["grid"] > band[-1]["grid"], "at the finest grid it leaves that band upwards")
    holds(abs(d[-1]) > abs(d[-2]) and d[-1] * d[-3] < 0, "the differences change sign and grow again")
    wpb = [e["at_limit"]["plastic_work"] for e in band]
    holds(last["at_limit"]["plastic_work"] > max(wpb), "the plastic work rises at the finest grid")
    ef = [e["at_limit"]["fracture_energy"] for e in vk]
    crack = [e["at_limit"]["crack_length"] for e in vk]
    holds(all(b < a for a, b in zip(ef, ef[1:])) and all(b > a for a, b in zip(crack, crack[1:])),
          "the fracture energy falls and the broken joints' length grows")
    paper = TABLE1["speed"]
    through = [e["grid"] for e in vk if e["v_bl"] < paper]
    holds(through == [e["grid"] for e in vk[1:]], "through at the paper's speed on every grid but the coarsest")
    lines += prose(
        f"**With membrane action the paper's rule does not settle.** {joined(_v(e) for e in vk)} m/s on "
        f"{', '.join(str(e['grid']) for e in vk)} points: differences {_signed(d)}. From {band[0]['grid']} to "
        f"{band[-1]['grid']} points v_bl stays within {lo:.0f}-{hi:.0f} m/s (about +-{50 * (hi - lo) / mid:.0f} % "
        f"around {mid:.0f}), and at {last['grid']} points it leaves that band upwards; the differences change "
        "sign and grow again, so no extrapolated value is justified. The plastic work at the limit stays "
        f"within {min(wpb):.0f}-{max(wpb):.0f} J from {band[0]['grid']} to {band[-1]['grid']} points and rises "
        f"to {last['at_limit']['plastic_work']:.0f} J at {last['grid']}, while the fracture energy falls as the "
        f"cracks localise ({joined(ef)} J) and the broken joints' length grows ({crack[0]:.2f} to "
        f"{crack[-1]:.2f} m): per metre of broken joints {joined((a / b for a, b in zip(ef, crack)), '{:.0f}')} "
        r"J/m, about as $1/\Delta x$. So the energy that fracture takes is a property of the grid, but at these "
        "grids it is a small part of the ball's budget (the plastic work and the plate's motion take most of "
        "it), which is why v_bl moves less than the fracture energy does. The paper reports the ball through "
        f"the plate at {paper:.0f} m/s; here it goes through at {paper:.0f} m/s on every grid from "
        f"{through[0]} points, and is stopped there only on {vk[0]['grid']} x {vk[0]['grid']}.", bullet=True)
    # the rules with G_c
    st, sh = _rows(res, "small", "toughness"), _rows(res, "small", "hinge")
    vt = _rows(res, "von_karman", "toughness")
    vt81 = next(e for e in vt if e["grid"] == sm[-1]["grid"])
    holds(all(_v(rows[-1]) > _v(rows[0]) for rows in (st, sh, vt)), "their v_bl rises with the grid")
    branch = max(sh, key=lambda e: e["at_limit"]["broken_joints"])
    at = lambda e, key: e["at_limit"][key]
    lines += prose(
        "**Energy per crack area is not enough.** Both rules with $G_c$ hold the energy per unit crack area "
        f"(tested), but their v_bl rises with the grid (small mode: toughness alone {st[0]['v_bl']:.0f} -> "
        f"{st[-1]['v_bl']:.0f} m/s, hinge {sh[0]['v_bl']:.0f} -> {sh[-1]['v_bl']:.0f} m/s at {sh[-1]['grid']} points; "
        f"membrane action: {vt[0]['v_bl']:.0f} -> {vt81['v_bl']:.0f} m/s at {vt81['grid']}, {vt[-1]['v_bl']:.0f} m/s "
        f"at {vt[-1]['grid']}): a joint of length $\\Delta x$ may now turn by an angle that does not fall with "
        r"$\Delta x$, so the plate takes a curvature that grows as $1/\Delta x$ before it cracks, and the plastic work at the limit "
        f"grows with it ({at(st[0], 'plastic_work'):.0f} -> {at(st[-1], 'plastic_work'):.0f} J for toughness alone "
        f"in small mode, {at(vt[0], 'plastic_work'):.0f} -> {at(vt81, 'plastic_work'):.0f} J with membrane action, "
        f"{at(vt[-1], 'plastic_work'):.0f} J at {vt[-1]['grid']}); with the hinge the cracks also branch "
        f"({at(sh[0], 'broken_joints')} -> {at(branch, 'broken_joints')} broken joints, fracture energy "
        f"{at(sh[0], 'fracture_energy'):.0f} -> {at(branch, 'fracture_energy'):.0f} J at {branch['grid']} points). "
        "In a model whose only deformation is bending of joints one spacing long, a fixed energy per crack "
        "area and a fixed strain at crack initiation pull against each other: the second is grid-objective "
        "in smooth regions, the first at a crack, and neither alone both.", bullet=True)
    # resultant links
    rs = _rows(res, "von_karman_resultant")
    d = _steps(rs)
    holds(any(x * y < 0 for x, y in zip(d, d[1:])), "the differences change sign")
    wpr = [at(e, "plastic_work") for e in rs]
    efr = [at(e, "fracture_energy") for e in rs]
    holds(all(b < a for a, b in zip(efr, efr[1:])), "the fracture energy falls as the cracks localise")
    layered = {e["grid"]: e for e in vk}
    gap = {e["grid"]: _v(e) - _v(layered[e["grid"]]) for e in rs if e["grid"] in layered}
    holds(sum(x > 0 for x in gap.values()) > len(gap) / 2, "higher than the layered sections on most grids")
    top = max(gap, key=gap.get)
    v5 = _v50_rows(res, "von_karman_resultant")
    vb = {e["grid"]: e for e in rs}
    holds(_overlap(v5), "its intervals overlap")
    spread = lambda xs: max(xs) - min(xs)
    holds(spread([e["v50"] for e in v5]) < spread([vb[e["grid"]]["v_bl"] for e in v5]),
          "its V50 moves less than v_bl between grids")
    below = [e["grid"] for e in v5 if e["v50"] < vb[e["grid"]]["v_bl"]]
    above = [e for e in v5 if e["v50"] >= vb[e["grid"]]["v_bl"]]
    holds(len(above) == 1 and below, "V50 below the centre-impact v_bl on all grids but one")
    above = above[0]
    lines += prose(
        f"**With resultant links the paper's rule changes by {abs(d[-1]):.1f} m/s from {rs[-2]['grid']} to "
        f"{rs[-1]['grid']} points** (the table above: differences {_signed(d)} m/s from {rs[0]['grid']} to "
        f"{rs[-1]['grid']}), close to the paper's {paper:.0f} m/s. Two successive grids agreeing is not a "
        "converged sequence: the differences change sign and do not shrink steadily, so no extrapolated value "
        "is given; the next grid (241 points) is what would tell. As with the layered sections, the plastic "
        f"work at the limit stays in a band ({min(wpr):.0f}-{max(wpr):.0f} J) while the fracture energy falls as "
        "the cracks localise. The resultant links give a higher v_bl than the layered sections on most grids "
        f"(up to {gap[top]:.0f} m/s at {top} points): a stretched link keeps its whole bending capacity, where "
        "the layered section's fibres share their yield between N and M. Its V50 moves less than v_bl between "
        f"grids and its {_count(len(v5))} intervals overlap ({', '.join(str(e['grid']) for e in v5)} points); on "
        f"{' and '.join(map(str, below))} points it lies below the centre-impact v_bl, as with the layered "
        f"sections, on {above['grid']} points {above['v50'] - vb[above['grid']]['v_bl']:.1f} m/s above it.",
        bullet=True)
    ratio = last["seconds"] / rs[-1]["seconds"]
    holds(ratio > 2 and rs[-1]["grid"] == last["grid"], "the layered sections' search several times the resultant links'")
    lines += prose(
        "So the ballistic limit of this model is a property of its grid with every rule it has; with "
        f"membrane action and the paper's rule it stays within about +-{50 * (hi - lo) / mid:.0f} % from "
        f"{band[0]['grid']} to {band[-1]['grid']} points (and rises to {last['v_bl']:.0f} m/s at {last['grid']} "
        f"points with the layered sections, {rs[-1]['v_bl']:.0f} m/s with the resultant links). What would "
        "decide the question is a rule whose initiation is a strain (or stress triaxiality) and whose "
        "propagation is an energy with a softening length that is fixed in metres, not in joints (a gauge "
        r"longer than $\Delta x$, over which the softening is spread), and finer grids: a "
        f"{rs[-1]['grid']}-point search takes about {rs[-1]['seconds'] / 60:.0f} min with the resultant links on "
        "this machine, the layered sections' several times that.", bullet=True)
    return lines


def _prose_search_161(res: dict) -> list:
    from taichi_dem.studies.scenes._common import holds, prose

    e = _rows(res, "von_karman")[-1]
    r = _one(res, "von_karman_resultant", "strain", e["grid"])
    lo, hi = e["bracket"]
    unstable = _speeds(e["note"])
    holds("unstable" in (e["note"] or "") and "not run again" in e["note"], "the unstable runs were not run again")
    holds(abs(e["at_limit"]["speed"] - hi) < 1e-9, "the lowest perforation is the bracket's top")
    speeds = ", ".join(f"{x:.1f}" for x in unstable[:-1]) + f" and {unstable[-1]:.1f}"
    return prose(
        f"**The layered sections' {e['grid']}-point search** (`--speeds 180 204 --start-from "
        "outputs/reference/fracture_rules.json`, its first batch inside the bracket of an earlier, unfinished "
        f"search): its last round stopped the ball at {lo:.1f} m/s and let it through at "
        f"{hi:.1f} m/s (residual {e['at_limit']['residual_speed']:.1f} m/s) and above, so v_bl = {e['v_bl']:.1f} m/s "
        f"in a {hi - lo:.1f} m/s bracket, {_v(r) - _v(e):.1f} m/s under the resultant links' {_v(r):.1f} m/s on the "
        f"same grid. {_count(len(unstable)).capitalize()} runs of that round ({speeds} m/s) went unstable at the "
        "default step; the bracket being narrow enough without them, they were not run again at half the step "
        "(`ballistic.limit` runs such a rerun only where the bracket needs it).")


def _write(out: Path, data: dict):
    from taichi_dem.io.export import provenance, write_json

    write_json(out, "fracture_rules.json", {**data, "provenance": provenance(Path(__file__).resolve().parents[1])})


def chart(res: dict, out: Path):
    from taichi_dem.studies.scenes._common import pyplot, save_figure

    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    for kin, ls in (("small", "-"), ("von_karman", "--"), ("von_karman_resultant", ":")):
        for rule, mk in (("strain", "o"), ("toughness", "s"), ("hinge", "^")):
            rows = sorted((s for s in res["searches"] if s["kinematics"] == kin and s["rule"] == rule
                           and s["v_bl"] is not None), key=lambda s: s["grid"])
            if not rows:
                continue
            n = [s["grid"] for s in rows]
            label = f"{kin}, {rule}"
            axes[0].plot(n, [s["v_bl"] for s in rows], ls, marker=mk, label=label)
            lim = [s["at_limit"] for s in rows]
            axes[1].plot(n, [a.get("fracture_energy") or math.nan for a in lim], ls, marker=mk, label=label)
            axes[2].plot(n, [a.get("plastic_work") or math.nan for a in lim], ls, marker=mk, label=label)
    for kin, c in (("small", "C0"), ("von_karman", "C3"), ("von_karman_resultant", "C2")):
        v = _v50_rows(res, kin)
        if v:
            n = [e["grid"] for e in v]
            mid = [e["v50"] for e in v]
            err = [[m - e["ci95"][0] for m, e in zip(mid, v)], [e["ci95"][1] - m for m, e in zip(mid, v)]]
            axes[0].errorbar(n, mid, yerr=err, fmt="x", color=c, capsize=3, label=f"{kin}, strain: V50 (95 %)")
    axes[0].axhline(200.0, color="0.6", lw=0.8)
    axes[0].set(xlabel="points a side", ylabel="ballistic limit v_bl [m/s]", title="v_bl (+-%g m/s)" % res["tol"])
    axes[1].set(xlabel="points a side", ylabel="fracture energy [J]", title="at the lowest perforating speed")
    axes[2].set(xlabel="points a side", ylabel="plastic work [J]", title="at the lowest perforating speed")
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    g = ", ".join(f"{k} {v / 1e3:.0f} kJ/m^2" for k, v in res["toughness_J_per_m2"].items())
    fig.suptitle(f"Table 1 impact: the paper's strain rule against a fracture toughness G_c ({g})")
    fig.tight_layout()
    save_figure(fig, out, "fracture_rules.png")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--grids", type=int, nargs="+", help="points a side (default: 21 31 41 61 81 small, 21 41 von Karman)")
    ap.add_argument("--kinematics", choices=("small", "von_karman", "von_karman_resultant", "von_karman_stress_resultant",
                                             "both"), default="both",
                    help="both: small and von_karman; von_karman_resultant: von Karman with section='resultant'; "
                         "von_karman_stress_resultant: with section='stress_resultant'")
    ap.add_argument("--v50", type=int, nargs="+", metavar="GRID",
                    help="instead of the searches: V50 of the paper's rule on these grids (with --kinematics)")
    ap.add_argument("--v50-runs", type=int, default=40, help="scattered runs per V50 (default 40)")
    ap.add_argument("--rules", nargs="+", choices=RULES, help="only these rules (default: all of each kinematics)")
    ap.add_argument("--tol", type=float, default=1.0)
    ap.add_argument("--speeds", type=float, nargs=2, default=(50.0, 900.0), metavar=("LO", "HI"),
                    help="the search's first batch spans LO..HI m/s (default 50 900; a known bracket with a "
                         "margin saves its first rounds on a fine grid; the batch checks both ends)")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--tables", action="store_true", help="print the docs' tables from the JSON in --out and stop")
    ap.add_argument("--out", default=None, help="default outputs/fracture_rules (--quick: ..._quick)")
    ap.add_argument("--reference", action="store_true",
                    help="also copy the picture and its JSON to outputs/reference/ (the docs')")
    ap.add_argument("--start-from", default=None, metavar="FILE",
                    help="where --out has no fracture_rules.json yet, start from this one's searches (e.g. "
                         "outputs/reference/fracture_rules.json)")
    a = ap.parse_args(argv)
    a.out = a.out or ("outputs/fracture_rules_quick" if a.quick else "outputs/fracture_rules")
    if a.tables:
        res = json.loads((Path(a.out) / "fracture_rules.json").read_text())
        print("\n\n".join("\n".join(table(res, k)) for k in RULES_OF if any(e["kinematics"] == k for e in res["searches"])))
        return
    out = Path(a.out)
    from taichi_dem.io.export import register_output

    earlier = None
    if a.start_from is not None:
        try:
            earlier = json.loads(Path(a.start_from).read_text())
        except (OSError, ValueError) as exc:
            ap.error(f"--start-from {a.start_from}: cannot read it as the study's JSON ({exc})")
        if not isinstance(earlier, dict) or not isinstance(earlier.get("searches"), list):
            ap.error(f"--start-from {a.start_from}: not a fracture_rules.json (no list of searches)")
    try:   # before any run: the files this run writes are its own (a copy put there is refused)
        for name in ("fracture_rules.json", "fracture_rules.png"):
            register_output(out, name)
    except FileExistsError as exc:
        ap.error(f"{exc} To build on earlier results, keep their JSON elsewhere and pass --start-from FILE.")
    if earlier is not None and not (out / "fracture_rules.json").exists():
        _write(out, earlier)
    td.init()
    if a.quick:
        grids, tol = {"small": [7, 9]}, 25.0
    else:
        grids = {"small": a.grids or [21, 31, 41, 61, 81], "von_karman": a.grids or [21, 41]}
        tol = a.tol
    if a.kinematics != "both":
        grids = {k: v for k, v in grids.items() if k == a.kinematics} or {a.kinematics: a.grids or [7, 9]}
    if a.v50:
        if a.kinematics == "both":
            ap.error("--v50 needs --kinematics small, von_karman or von_karman_resultant")
        run_v50(a.v50, a.kinematics, a.v50_runs, Path(a.out), tol)
    else:
        run(grids, tol, Path(a.out), rules=a.rules, speeds=a.speeds)
    if a.reference:
        from taichi_dem.studies.scenes._common import copy_to_reference

        out = Path(a.out)
        copy_to_reference([out / "fracture_rules.png", out / "fracture_rules.json"],
                          Path(__file__).resolve().parents[1] / "outputs" / "reference")


if __name__ == "__main__":
    main()
