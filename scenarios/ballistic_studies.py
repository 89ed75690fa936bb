"""The ballistic-limit studies of the Table 1 plate, on taichi_dem.studies.sweep / taichi_dem.studies.ballistic:

  options  21 x 21: v_bl per modelling option (fracture joint/element x contact Hertz/linear) by
           batched bisection to +-1 m/s, and V50 with its 95 % likelihood-ratio interval from runs
           whose impact point (uniform within one cell around the centre), yield stress (cov 5 %)
           and fracture strain (cov 10 %) are scattered;
  sources  which scatter moves V50: the impact point alone, the material alone (joint/Hertz, 21 x 21);
  grids    the same on 31, 41, 61, 81 points a side (the paper's fracture rule: a strain limit,
           no length scale), so one sees how far the grid moves v_bl and V50;
  readings "why not 200 m/s": each reading of the paper that the code has (what fails, contact
           law, contact stiffness, element mass tributary or sphere, whether a failed element
           still meets the ball, twisting joints elastic or under the moment law) with its v_bl
           and its outcome at 200 m/s.

Every run goes to one resumable file, outputs/ballistic_studies/runs.csv: a rerun (or another
part asking for the same run) takes it from there.

    python scenarios/ballistic_studies.py                 # all four parts (about 10 min on 2 cores)
    python scenarios/ballistic_studies.py options grids   # some parts
    python scenarios/ballistic_studies.py --quick         # 7 x 7 / 9 x 9 plates, coarse tolerances (< 1 min)
"""
from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

import taichi_dem as td
from taichi_dem import ballistic
from taichi_dem.studies.scenes._common import tidy_note
from taichi_dem.studies.scenes.ball_impact import TABLE1, table1_case

OPTIONS = (("joint", "hertz"), ("element", "hertz"), ("joint", "linear"), ("element", "linear"))
SCATTER = ballistic.TABLE1_SCATTER   # impact point within a cell, yield cov 5 %, fracture strain cov 10 %
T_END = 800e-6
# the critical step falls as dx^2: 9.0e-7 s at 21 points, about 1.0e-7 s at 61 and 5.6e-8 s at 81
DT = {21: 1e-7, 31: 1e-7, 41: 1e-7, 61: 5e-8, 81: 4e-8}

FULL = {
    "options": {"grid": 21, "tol": 1.0, "per_round": 8, "v50_runs": 100, "v50_batch": 20},
    # grid -> (tol, V50 runs per option, options with V50)
    "grids": {21: (1.0, 100, "all"), 31: (1.0, 40, "all"), 41: (1.0, 40, "all"),
              61: (1.0, 40, "all"), 81: (1.0, 40, "all")},
    "readings": {"grid": 21, "tol": 1.0},
}
QUICK = {
    "options": {"grid": 7, "tol": 25.0, "per_round": 4, "v50_runs": 8, "v50_batch": 4},
    "grids": {7: (25.0, 8, "all"), 9: (25.0, 8, "joint/hertz")},
    "readings": {"grid": 7, "tol": 25.0},
}
# (label, fracture_mode, contact_law, contact_scale, other Case options): contact_scale multiplies
# the contact modulus (Hertz: F = 4/3 E* sqrt(R*) d^1.5; the linear law's stiffness is derived from
# the same modulus); the other options are the Case's readings (element_mass, failed_elements,
# twisting), the default where not named
READINGS = (
    ("joint / Hertz E* (default)", "joint", "hertz", 1.0, {}),
    ("element / Hertz E*", "element", "hertz", 1.0, {}),
    ("joint / linear", "joint", "linear", 1.0, {}),
    ("element / linear", "element", "linear", 1.0, {}),
    ("joint / Hertz 0.1 E*", "joint", "hertz", 0.1, {}),
    ("joint / Hertz 10 E*", "joint", "hertz", 10.0, {}),
    ("element / Hertz 0.1 E*", "element", "hertz", 0.1, {}),
    ("element / Hertz 10 E*", "element", "hertz", 10.0, {}),
    ("joint / Hertz, sphere masses", "joint", "hertz", 1.0, {"element_mass": "sphere"}),
    ("element / Hertz, sphere masses", "element", "hertz", 1.0, {"element_mass": "sphere"}),
    ("element / Hertz, failed elements vanish", "element", "hertz", 1.0, {"failed_elements": "vanish"}),
    ("joint / Hertz, plastic twisting", "joint", "hertz", 1.0, {"twisting": "plastic"}),
    ("element / Hertz, plastic twisting", "element", "hertz", 1.0, {"twisting": "plastic"}),
    ("element / Hertz, all three (sphere, vanish, plastic twisting)", "element", "hertz", 1.0,
     {"element_mass": "sphere", "failed_elements": "vanish", "twisting": "plastic"}),
)


def make_case(speed, fracture_mode="joint", contact_law="hertz", grid=21, dt=1e-7, contact_scale=1.0,
              offset_x=0.0, offset_y=0.0, yield_stress=None, fracture_strain=None, element_mass="tributary",
              failed_elements="meet_ball", twisting="elastic"):
    """Table 1 on ``grid`` points a side with time step ``dt``; contact modulus x ``contact_scale``;
    element_mass, failed_elements, twisting: the Case's readings of the paper."""
    cm = None if contact_scale == 1.0 else contact_scale * TABLE1["young"]
    return table1_case(speed, fracture_mode=fracture_mode, contact_law=contact_law, shape=(grid, grid), dt=dt,
                       contact_modulus=cm, offset_x=offset_x, offset_y=offset_y, yield_stress=yield_stress,
                       fracture_strain=fracture_strain, element_mass=element_mass, failed_elements=failed_elements,
                       twisting=twisting)


def dt_for(n):
    return DT.get(n, min(1e-7, 0.45 * 9.0e-7 * (20.0 / (n - 1)) ** 2))


class Study:
    def __init__(self, out, quick):
        self.folder = Path(out)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.cfg = QUICK if quick else FULL
        self.common = dict(t_end=T_END, out=self.folder / "runs.csv", progress=False)

    def limit(self, grid, mode, law, tol, per_round=8, scale=1.0, speeds=(50.0, 800.0), extra=None):
        fixed = {"fracture_mode": mode, "contact_law": law, "grid": grid, "dt": dt_for(grid)}
        if scale != 1.0:
            fixed["contact_scale"] = scale
        fixed.update(extra or {})   # only the readings that differ from the default: the rows of the
        # default reading keep their keys (and their runs in runs.csv)
        return ballistic.limit(make_case, speeds, tol, per_round=per_round, **self.common, **fixed), fixed

    def v50(self, fixed, v_bl, runs, batch, seed=0):
        got = ballistic.scattered_runs(make_case, runs, seed, SCATTER, v_bl, 0.15, fixed, batch, self.common)
        try:
            fit = ballistic.v50(got)
        except ValueError as exc:
            fit = {"note": str(exc)}
        return fit, got

    def option_entry(self, grid, mode, law, tol, v50_runs, v50_batch):
        t0 = time.perf_counter()
        lim, fixed = self.limit(grid, mode, law, tol)
        e = {"limit": lim, "v50": None, "scatter_runs": []}
        if v50_runs and lim["v_bl"] is not None:
            fit, got = self.v50(fixed, lim["v_bl"], v50_runs, v50_batch)
            e["v50"] = fit if "v50" in fit else None
            e["v50_note"] = fit.get("note")
            e["scatter_runs"] = got
        e["seconds"] = time.perf_counter() - t0
        return e


def _summary(e):
    lim, fit = e["limit"], e.get("v50")
    s = {k: lim[k] for k in ("v_bl", "bracket", "tol", "a", "p", "rms", "rounds", "note")}
    s["bisection_runs"] = len(lim["runs"])
    if fit:
        s.update({k: fit[k] for k in ("v50", "ci95", "sigma", "v10", "v90", "n", "perforated")})
    s["v50_note"] = e.get("v50_note")
    s["seconds"] = e.get("seconds")
    return s


def _write(folder, name, data):
    from taichi_dem.io.export import provenance

    data = {**data, "provenance": provenance(Path(__file__).resolve().parents[1])}
    (folder / name).write_text(json.dumps(data, indent=1, default=float))


def part_options(st: Study):
    c = st.cfg["options"]
    entries, t0 = {}, time.perf_counter()
    for mode, law in OPTIONS:
        entries[f"{mode}/{law}"] = st.option_entry(c["grid"], mode, law, c["tol"], c["v50_runs"], c["v50_batch"])
        print(f"  options {mode}/{law}: {_line(_summary(entries[f'{mode}/{law}']))}", flush=True)
    ballistic.chart(entries, st.folder, "ballistic_options.png")
    res = {"grid": c["grid"], "scatter": SCATTER, "seconds": time.perf_counter() - t0,
           "options": {k: _summary(e) for k, e in entries.items()}}
    _write(st.folder, "ballistic_options.json", res)
    return res


def part_grids(st: Study):
    res, t0 = {"scatter": SCATTER, "grids": {}}, time.perf_counter()
    for n, (tol, runs, with_v50) in st.cfg["grids"].items():
        row = {}
        for mode, law in OPTIONS:
            key = f"{mode}/{law}"
            want = runs if with_v50 == "all" or with_v50 == key else 0
            batch = 20 if want >= 100 else (10 if want >= 40 else 8)
            e = st.option_entry(n, mode, law, tol, want, batch)
            row[key] = _summary(e)
            print(f"  grid {n}: {key}: {_line(row[key])}", flush=True)
        res["grids"][str(n)] = {"dt": dt_for(n), "tol": tol, "options": row}
        _write(st.folder, "ballistic_grids.json", {**res, "seconds": time.perf_counter() - t0})
    res["seconds"] = time.perf_counter() - t0
    _write(st.folder, "ballistic_grids.json", res)
    grids_chart(res, st.folder)
    return res


def part_readings(st: Study):
    from taichi_dem import sweep

    c = st.cfg["readings"]
    n, t0 = c["grid"], time.perf_counter()
    rows = []
    for label, mode, law, scale, extra in READINGS:
        lim, fixed = st.limit(n, mode, law, c["tol"], scale=scale, speeds=(50.0, 1000.0), extra=extra)
        rows.append({"reading": label, "fracture_mode": mode, "contact_law": law, "contact_scale": scale,
                     "element_mass": extra.get("element_mass", "tributary"),
                     "failed_elements": extra.get("failed_elements", "meet_ball"),
                     "twisting": extra.get("twisting", "elastic"),
                     **{k: lim[k] for k in ("v_bl", "bracket", "note")}, "_fixed": fixed})
    at200 = sweep.run(make_case, [{**r["_fixed"], "speed": 200.0} for r in rows], **st.common)
    for r, g in zip(rows, at200):
        del r["_fixed"]
        r["at_200"] = {k: g.get(k) for k in ("outcome", "residual_speed", "ball_vz", "broken_joints", "plastic_work",
                                              "fracture_energy", "t", "energy_error")}
        print(f"  reading {r['reading']}: v_bl {r['v_bl']}, at 200 m/s {r['at_200']['outcome']}", flush=True)
    res = {"grid": n, "readings": rows, "seconds": time.perf_counter() - t0}
    _write(st.folder, "ballistic_readings.json", res)
    readings_chart(res, st.folder)
    return res


#: the JSON each part writes (and --reference copies to outputs/reference/): the data of the
#: study page's blocks, docs/studies/ballistic.md (scenarios/study_pages.py)
DATA = {"options": "ballistic_options.json", "sources": "ballistic_sources.json",
        "grids": "ballistic_grids.json", "readings": "ballistic_readings.json",
        # the page's readings in words (tests/test_page_numbers.py: no number typed in its prose)
        "grid_findings": "ballistic_grids.json",
        "conclusion": ("ballistic_readings.json", "ballistic_options.json"),
        "finer_grids": ("ballistic_grids.json", "ballistic_readings.json")}


def _label(key: str) -> str:
    return key.replace("/", " / ").replace("hertz", "Hertz")


def _grid_moves(res: dict, value: str):
    """(range, option, from grid, to grid) of the option whose ``value`` ("v_bl", "v50") the grid
    moves the most: its largest minus its smallest over the grids (the smaller grid first)."""
    best = None
    for key in (f"{m}/{law}" for m, law in OPTIONS):
        got = [(int(n), g["options"][key][value]) for n, g in res["grids"].items()
               if g["options"][key].get(value) is not None]
        lo, hi = min(got, key=lambda x: (x[1], x[0])), max(got, key=lambda x: (x[1], -x[0]))
        if best is None or hi[1] - lo[1] > best[0]:
            best = (hi[1] - lo[1], key, *sorted((lo[0], hi[0])))
    return best


def _grid_findings(res: dict) -> list:
    """The grid part's readings in words: how far the grid moves v_bl and V50, and how the options'
    ordering changes (raises where the data no longer bear the words out)."""
    dv, kv, av, bv = _grid_moves(res, "v_bl")
    d5, k5, a5, b5 = _grid_moves(res, "v50")
    grids = sorted(res["grids"], key=int)
    fine, finest = grids[-2], grids[-1]
    vbl = lambda n, k: res["grids"][n]["options"][k]["v_bl"]
    keys = [f"{m}/{law}" for m, law in OPTIONS]
    settled = max(abs(vbl(finest, k) - vbl(fine, k)) for k in keys)
    if settled < 5.0:
        raise ValueError(f"the finest two grids' v_bl agree to {settled:.1f} m/s: the words 'without a trend that "
                         "settles' no longer hold")
    if d5 < 0.8 * dv:
        raise ValueError(f"V50 moves {d5:.0f} m/s against v_bl's {dv:.0f}: not 'nearly as much'")
    coarse = grids[0]
    top2 = sorted(keys, key=lambda k: vbl(coarse, k))[-2:]
    if not all(k.startswith("element/") for k in top2):
        raise ValueError(f"on {coarse} points the two highest limits are {top2}, not element-wise fracture's")
    order = {(max(keys, key=lambda k: vbl(n, k)), min(keys, key=lambda k: vbl(n, k))) for n in (fine, finest)}
    if len(order) != 1:
        raise ValueError(f"the highest and lowest options differ between {fine} and {finest} points: {order}")
    (high, low), = order
    return [f"The grid moves v_bl by up to {dv:.0f} m/s ({_label(kv)}, from {av} to {bv} points) and V50 by "
            f"nearly as much ({d5:.0f} m/s: {_label(k5)}, from {a5} to {b5} points), without a trend that settles by "
            f"{finest} points; the ordering of the options changes with the grid too (on {coarse} x {coarse} "
            f"element-wise fracture gives the two highest limits; on {fine} and {finest} {_label(high)} gives the "
            f"highest and {_label(low)} the lowest)."]


def _reading(rows, name):
    got = [r for r in rows if r["reading"] == name]
    if len(got) != 1:
        raise ValueError(f"the readings part has no single reading {name!r}")
    return got[0]


def _single_changes(rows):
    """{reading: its v_bl less its fracture mode's default row's} of every single reading (not
    the defaults, not "all three")."""
    base = {m: _reading(rows, f"{m} / Hertz E*" + (" (default)" if m == "joint" else ""))["v_bl"]
            for m in ("joint", "element")}
    return {r["reading"]: r["v_bl"] - base[r["fracture_mode"]] for r in rows
            if r["v_bl"] is not None and not r["reading"].startswith(("joint / Hertz E*", "element / Hertz E*"))
            and "all three" not in r["reading"] and not r["reading"].endswith("/ linear")}


def _conclusion(res) -> list:
    """The readings part's conclusion and what the three Case options do, in words."""
    readings, options = res
    rows, grid = readings["readings"], readings["grid"]
    if any(r["at_200"]["outcome"] != "stopped" for r in rows):
        raise ValueError("a reading perforates at 200 m/s: the words 'no reading perforates' no longer hold")
    vz = [r["at_200"]["ball_vz"] for r in rows]
    if min(vz) <= 0:
        raise ValueError("a ball does not leave upwards at 200 m/s")
    lowest = min(rows, key=lambda r: r["v_bl"])
    v50 = {k: s["v50"] for k, s in options["options"].items() if s.get("v50") is not None}
    low50 = min(v50, key=v50.get)
    base = {m: _reading(rows, f"{m} / Hertz E*" + (" (default)" if m == "joint" else "")) for m in ("joint", "element")}
    tw = {m: _reading(rows, f"{m} / Hertz, plastic twisting") for m in ("joint", "element")}
    sph = {m: _reading(rows, f"{m} / Hertz, sphere masses") for m in ("joint", "element")}
    van = _reading(rows, "element / Hertz, failed elements vanish")
    three = _reading(rows, "element / Hertz, all three (sphere, vanish, plastic twisting)")
    changes = _single_changes(rows)
    most = max(changes, key=lambda k: abs(changes[k]))
    if most != "element / Hertz, plastic twisting":
        raise ValueError(f"the reading that moves v_bl the most is {most!r}, not element fracture's plastic twisting")
    if abs(tw["joint"]["v_bl"] - base["joint"]["v_bl"]) > 10.0:
        raise ValueError("plastic twisting moves joint fracture's v_bl too: 'only with element fracture' no longer holds")
    if not sph["joint"]["at_200"]["ball_vz"] > base["joint"]["at_200"]["ball_vz"]:
        raise ValueError("sphere masses no longer make the ball rebound harder")
    if not three["v_bl"] > tw["element"]["v_bl"]:
        raise ValueError("all three together are no longer above plastic twisting alone")
    dv = lambda r, m: r["v_bl"] - base[m]["v_bl"]
    return [
        f"**Conclusion.** No reading the code has perforates at 200 m/s on {grid} x {grid}, the three Case options "
        f"included, alone or together: all {len(rows)} stop the ball at 200 m/s (it leaves upwards at "
        f"{min(vz):+.0f} to {max(vz):+.0f} m/s), and the lowest v_bl is still {lowest['v_bl']:.0f} m/s "
        f"({lowest['reading']}); the lowest V50 under scatter is {_label(low50)}'s (the options table; V50 was not "
        "run for the other readings). What the three Case options do on this grid:",
        "",
        f"- *Plastic twisting* moves v_bl the most of any single reading, and only with element fracture: "
        f"{base['element']['v_bl']:.0f} -> {tw['element']['v_bl']:.0f} m/s ({dv(tw['element'], 'element'):+.0f} m/s); "
        f"with joint fracture {base['joint']['v_bl']:.0f} -> {tw['joint']['v_bl']:.0f} m/s. Presumably because in "
        "joint mode a twist cell is released as soon as a bending joint at a corner breaks, so its cap hardly "
        "matters, while in element mode it is released only with a failed corner element and, elastic, carried the "
        "load around the failed centre.",
        f"- *A failed element that vanishes* lowers element fracture's v_bl by {-dv(van, 'element'):.0f} m/s "
        f"({van['v_bl']:.0f} m/s) but changes little at 200 m/s: there one element fails "
        f"({van['at_200']['broken_joints']:.0f} joints) and the ball does not fit through the hole of one element: "
        "it rests on the four neighbours (looked at by hand at two times of that run), which stop it; with "
        "\"meet_ball\" the failed element has already flown ahead of the ball by then.",
        f"- *Sphere masses* move v_bl by {dv(sph['joint'], 'joint'):+.0f} m/s (joint) and "
        f"{dv(sph['element'], 'element'):+.0f} m/s (element) and make the ball rebound harder at 200 m/s "
        f"({sph['joint']['at_200']['ball_vz']:+.0f} m/s with joint fracture, against "
        f"{base['joint']['at_200']['ball_vz']:+.1f} m/s).",
        f"- *All three together* (element fracture): {three['v_bl']:.0f} m/s, above plastic twisting alone."]


def _finer_grids(res) -> list:
    """Where the finer grids' readings fall below 200 m/s, and how far the grid and a reading move v_bl."""
    grids_res, readings = res
    keys = [f"{m}/{law}" for m, law in OPTIONS]
    below = lambda value: [(n, [k for k in keys if (grids_res["grids"][n]["options"][k].get(value) or 1e9) < 200.0])
                           for n in sorted(grids_res["grids"], key=int) if int(n) > readings["grid"]]
    say = lambda got: " and ".join(f"on {n} x {n} ({', '.join(_label(k) for k in ks)})" for n, ks in got if ks)
    v50, vbl = say(below("v50")), say(below("v_bl"))
    if not v50:
        raise ValueError("no V50 of a finer grid falls below 200 m/s")
    dv, kv, _, _ = _grid_moves(grids_res, "v_bl")
    changes = _single_changes(readings["readings"])
    most = max(changes, key=lambda k: abs(changes[k]))
    return [f"On finer grids some readings come near or below 200 m/s: V50 falls below it {v50}"
            + (f", and so does v_bl {vbl}" if vbl else "") + " (the grid table). So the paper's perforation at "
            "200 m/s is within what this model gives for some grid and reading, but not robustly and not on the "
            f"paper's own {readings['grid']} x {readings['grid']} grid with any of the {len(readings['readings'])} "
            f"readings. Since the grid alone moves v_bl by up to {dv:.0f} m/s ({_label(kv)}) and one reading "
            f"({most.split(', ')[-1]}) by {abs(changes[most]):.0f} m/s on one option, a match at 200 m/s would not "
            "tell the readings apart. Not run: the new readings on the finer grids and under scatter."]


def _vbl(s, notes=None):
    if s["v_bl"] is None:
        return "none found"
    return f"{s['v_bl']:.1f}" + (f" ({notes[id(s)]})" if notes and id(s) in notes else "")


def _v50(s):
    return f"{s['v50']:.1f} [{s['ci95'][0]:.1f}, {s['ci95'][1]:.1f}]" if "v50" in s else "not run"


def table(res: dict, which: str) -> list:
    """The study page's tables (docs/studies/ballistic.md, data blocks) as Markdown lines, from the
    JSON of part ``which`` ("options", "sources", "grids", "readings"), and its readings in words
    ("grid_findings"; "conclusion" and "finer_grids", from two parts' JSON each, as DATA names them)."""
    if which == "options":
        rows = ["| fracture / contact | v_bl (bracket: stopped, perforated) | V50 [95 % CI] | sigma | runs "
                "(bisection + scattered) |", "|---|---|---|---|---|"]
        for key, s in res["options"].items():
            label = key.replace("/", " / ").replace("hertz", "Hertz") + (" (default)" if key == "joint/hertz" else "")
            rows.append(f"| {label} | {_vbl(s)} m/s ({s['bracket'][0]:.1f}, {s['bracket'][1]:.1f}) | {_v50(s)} m/s "
                        f"| {s['sigma']:.1f} m/s | {s['bisection_runs']} + {s.get('n', 0)} |" if "v50" in s else
                        f"| {label} | {_vbl(s)} m/s ({s['bracket'][0]:.1f}, {s['bracket'][1]:.1f}) | not run | | "
                        f"{s['bisection_runs']} |")
        return rows + ["", f"*{res['grid']} x {res['grid']}; the part took {res['seconds']:.0f} s.*"]
    if which == "sources":
        rows = [f"| scatter ({res['option'].replace('hertz', 'Hertz')}, {res['grid']} x {res['grid']}) | V50 [95 % CI] "
                "| sigma | runs, perforated |", "|---|---|---|---|"]
        for label, s in res["sources"].items():
            rows.append(f"| {label} | {_v50(s)} m/s | {s['sigma']:.1f} m/s | {s['n']}, {s['perforated']} |"
                        if "v50" in s else f"| {label} | {s.get('note', 'no fit')} | | |")
        return rows
    if which == "grids":
        keys = [f"{m}/{law}" for m, law in OPTIONS]
        rows = ["| points | " + " | ".join(k.replace("/", " / ").replace("hertz", "Hertz") + " v_bl, V50 [CI]"
                                        for k in keys) + " | dt [s] |", "|---" * (len(keys) + 2) + "|"]
        notes = []
        for n in sorted(res["grids"], key=int):
            g = res["grids"][n]
            cells = []
            for k in keys:
                s = g["options"][k]
                cell = _vbl(s)
                if s.get("note"):
                    notes.append(f"{n} x {n}, {k}: {tidy_note(s['note'])}")
                    cell += f" ({len(notes)})"
                cells.append(cell + (f", {_v50(s)}" if "v50" in s else ""))
            rows.append(f"| {n} | " + " | ".join(cells) + f" | {g['dt']:.2g} |")
        return rows + [""] + [f"({k + 1}) {note}" + ("" if note.endswith(".") else ".") for k, note in enumerate(notes)] \
            + (["", f"*The part took {res['seconds'] / 60:.1f} min.*"] if "seconds" in res else [])
    if which == "readings":
        rows = ["| reading (what fails / contact law and stiffness) | v_bl | at 200 m/s | ball v_z at the end "
                "| broken joints | plastic work |", "|---|---|---|---|---|---|"]
        notes = []
        for r in res["readings"]:
            v = f"{r['v_bl']:.1f} m/s" if r["v_bl"] is not None else "none found"
            if r.get("note"):
                notes.append(f"{r['reading']}: {tidy_note(r['note'])}")
                v += f" ({len(notes)})"
            a = r["at_200"]
            rows.append(f"| {r['reading']} | {v} | {a['outcome']} | {a['ball_vz']:+.1f} m/s | {a['broken_joints']:.0f} "
                        f"| {a['plastic_work']:.0f} J |")
        return rows + [""] + [f"({k + 1}) {note}" + ("" if note.endswith(".") else ".") for k, note in enumerate(notes)] \
            + ["", f"*{res['grid']} x {res['grid']}; the part took {res['seconds']:.0f} s.*"]
    if which == "grid_findings":
        return _grid_findings(res)
    if which == "conclusion":
        return _conclusion(res)
    if which == "finer_grids":
        return _finer_grids(res)
    raise ValueError(f"which = {which!r}: expected one of {sorted(DATA)}")


def _line(s):
    t = f"v_bl {s['v_bl']:.1f} [{s['bracket'][0]:.1f}, {s['bracket'][1]:.1f}]" if s["v_bl"] is not None else \
        f"no v_bl ({s['note']})"
    if "v50" in s:
        t += f", V50 {s['v50']:.1f} [{s['ci95'][0]:.1f}, {s['ci95'][1]:.1f}] (n={s['n']})"
    return t + f", {s['seconds']:.0f} s"


def grids_chart(res, folder):
    from taichi_dem.studies.scenes._common import pyplot, save_figure

    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    grids = sorted(int(n) for n in res["grids"])
    for k, (mode, law) in enumerate(OPTIONS):
        key = f"{mode}/{law}"
        g = [n for n in grids if res["grids"][str(n)]["options"][key]["v_bl"] is not None]
        o = [res["grids"][str(n)]["options"][key] for n in g]
        x = np.array(g) + (k - 1.5) * 0.6
        line, = axes[0].plot(x, [s["v_bl"] for s in o], "o-", label=key)
        axes[0].vlines(x, [s["bracket"][0] for s in o], [s["bracket"][1] for s in o], color=line.get_color())
        gv = [(xx, s) for xx, s in zip(x, o) if "v50" in s]
        if gv:
            xs, ss = zip(*gv)
            axes[1].errorbar(xs, [s["v50"] for s in ss],
                             yerr=[[s["v50"] - s["ci95"][0] for s in ss], [s["ci95"][1] - s["v50"] for s in ss]],
                             fmt="s-", capsize=3, color=line.get_color(), label=key)
    for ax, what in zip(axes, ("v_bl (impact at the centre node), bracket as bar", "V50 under scatter, 95 % LR interval")):
        ax.axhline(200.0, color="gray", ls=":", lw=1)
        ax.set_xticks(grids)
        ax.set_xlabel("points a side")
        ax.set_ylabel("[m/s]")
        ax.set_title(what, fontsize=9)
        ax.legend(fontsize=7)
    axes[0].text(grids[0], 205, "paper: perforates at 200 m/s", fontsize=7, color="gray")
    fig.tight_layout()
    return save_figure(fig, folder, "ballistic_grids.png")


def readings_chart(res, folder):
    from taichi_dem.studies.scenes._common import pyplot, save_figure

    plt = pyplot()
    rows = res["readings"]
    fig, ax = plt.subplots(figsize=(9.5, 1.2 + 0.3 * len(rows)))
    y = np.arange(len(rows))[::-1]
    for yy, r in zip(y, rows):
        perf = r["at_200"]["outcome"] == "perforation"
        if r["v_bl"] is not None:
            ax.barh(yy, r["v_bl"], color="tab:red" if perf else "tab:blue", alpha=0.7)
            ax.text(r["v_bl"] + 5, yy, f"{r['v_bl']:.0f} m/s; 200 m/s: {r['at_200']['outcome']}", va="center", fontsize=7)
        else:
            ax.text(5, yy, f"{r['note']}; 200 m/s: {r['at_200']['outcome']}", va="center", fontsize=7)
    ax.axvline(200.0, color="k", ls=":", lw=1)
    ax.set_yticks(y)
    ax.set_yticklabels([r["reading"] for r in rows], fontsize=8)
    ax.set_xlabel("ballistic limit v_bl [m/s] (impact at the centre node)")
    ax.set_title(f"Readings of the paper, {res['grid']} x {res['grid']}: v_bl and the outcome at 200 m/s", fontsize=9)
    ax.set_xlim(0, max([r["v_bl"] or 0 for r in rows] + [200]) * 1.45)
    fig.tight_layout()
    return save_figure(fig, folder, "ballistic_readings.png")


def part_sources(st: Study):
    """Which scatter moves V50 off the centred v_bl: the impact point alone, the material alone
    (joint/Hertz on the options grid, 64 runs each, speeds uniform in 200-300 m/s)."""
    from taichi_dem import sweep

    n = st.cfg["options"]["grid"]
    half = 0.5 * TABLE1["size"] / (n - 1)
    what = {"impact point only": {"offset_x": sweep.uniform(-half, half), "offset_y": sweep.uniform(-half, half)},
            "material only": {"yield_stress": sweep.normal(TABLE1["yield_stress"], cov=SCATTER["yield"]),
                              "fracture_strain": sweep.normal(TABLE1["fracture_strain"], cov=SCATTER["fracture"])}}
    res, t0 = {"grid": n, "option": "joint/hertz", "sources": {}}, time.perf_counter()
    for label, dists in what.items():
        rows = sweep.sample(64, 5, speed=sweep.uniform(200.0, 300.0), grid=n, dt=dt_for(n), **dists)
        got = sweep.run(make_case, rows, batch=64, **st.common)
        try:
            fit = ballistic.v50(got)
            res["sources"][label] = {k: fit[k] for k in ("v50", "ci95", "sigma", "n", "perforated")}
        except ValueError as exc:
            res["sources"][label] = {"note": str(exc)}
        print(f"  sources {label}: {res['sources'][label]}", flush=True)
    res["seconds"] = time.perf_counter() - t0
    _write(st.folder, "ballistic_sources.json", res)
    return res


PARTS = {"options": part_options, "sources": part_sources, "grids": part_grids, "readings": part_readings}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("parts", nargs="*", default=list(PARTS), help=f"parts to run (default all: {list(PARTS)})")
    p.add_argument("--quick", action="store_true", help="small plates and coarse tolerances (for tests)")
    p.add_argument("--out", default=None, help="output folder (default outputs/ballistic_studies[_quick])")
    p.add_argument("--reference", action="store_true",
                   help="also copy the pictures and the JSON of the parts run to outputs/reference/ (the "
                        "docs'; untouched without it)")
    args = p.parse_args(argv)
    bad = [x for x in args.parts if x not in PARTS]
    if bad:
        p.error(f"unknown part(s) {bad}; choose from {list(PARTS)}")
    td.init()
    st = Study(args.out or ("outputs/ballistic_studies_quick" if args.quick else "outputs/ballistic_studies"), args.quick)
    out = {}
    for name in args.parts:
        t0 = time.perf_counter()
        print(f"== {name}", flush=True)
        out[name] = PARTS[name](st)
        print(f"== {name}: {time.perf_counter() - t0:.0f} s", flush=True)
        picture = st.folder / f"ballistic_{name}.png"
        if args.reference:       # the part's JSON, and its picture (the sources part draws none)
            from taichi_dem.studies.scenes._common import copy_to_reference

            copy_to_reference([picture] * picture.exists() + [st.folder / DATA[name]],
                              Path(__file__).resolve().parents[1] / "outputs" / "reference")
    return out


if __name__ == "__main__":
    main()
