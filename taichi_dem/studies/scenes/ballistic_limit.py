"""Ballistic limit of the Table 1 plate: residual ball speed against impact speed, for each open
modelling choice (fracture of a joint or of a whole element; Hertz or linear contact), so the
chart shows how much each choice moves the result.

A sweep of speeds brackets each option's limit v_bl (the highest speed that stops the ball below
the lowest that perforates); rounds of bisection inside the brackets, all options' runs of a
round in one ensemble, narrow them to ``tol``; the Recht-Ipson curve v_r = a (v_i^p - v_bl^p)^(1/p)
is then fitted to the perforating runs with v_bl fixed at the bracket's midpoint. (A fit of v_bl
itself to a coarse sweep puts it tens of m/s from the bisected value: the sweep holds one or two
perforating speeds near the limit.)
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from . import _common as C
from .ball_impact import TABLE1, table1_case
from ..._checks import require_real
from ...backend import init
from ...io.export import write_json
from ...run.ensemble import Ensemble
from ...run.stop import ball_decided, ball_outcome, met_plate
from ..ballistic import bracket

NAME = "ballistic_limit"
DESCRIPTION = "Residual speed vs impact speed and the Recht-Ipson ballistic limit, per modelling option"
DEFAULT_OUT = "outputs/ballistic_limit"
SPEEDS = (50, 100, 150, 200, 250, 300, 350, 400, 500, 600, 800)
OPTIONS = (("joint", "hertz"), ("element", "hertz"), ("joint", "linear"), ("element", "linear"))
TOL = 1.0          # [m/s]: the bisection ends when a bracket is at most 2 TOL wide
PER_ROUND = 3      # speeds per option and bisection round (the bracket shrinks 4x a round)
MAX_ROUNDS = 8


def impact_outcomes(runs, t_max: float = 800e-6, segment: float = 25e-6) -> list:
    """Run the impacts ``runs`` = [(speed, fracture_mode, contact_law), ...] as ONE Ensemble (one
    compiled program and one launch per sample for all impacts of an option), each until its ball
    is decided (through the plate and moving away, or moving back up, not touching) or t_max;
    the outcome is judged every ``segment`` seconds."""
    cases = [table1_case(v, fracture_mode=mode, contact_law=law) for v, mode, law in runs]
    ens = Ensemble(cases)
    try:
        results = ens.run(t_max, samples=max(1, int(round(t_max / segment))), stop=ball_decided)
    finally:
        ens.close()
    rows = []
    for (v, mode, law), case, res in zip(runs, cases, results):
        state = {"case": case, "ball_position": res.ball_position[-1], "ball_velocity": res.ball_velocity[-1],
                 "contact_force": res.series["contact_force"][-1]}
        outcome = ball_outcome(state)
        if not met_plate(res):
            outcome = "no contact"      # the ball has not reached the plate by t_max
        vz = float(res.ball_velocity[-1, 2])
        rows.append({"speed": float(v), "fracture_mode": mode, "contact_law": law,
                     "outcome": outcome if outcome != "embedded" else "undecided",
                     "residual_speed": -vz if outcome == "perforation" else 0.0,
                     "time_us": float(res.t[-1]) * 1e6, "plastic_work": float(res.series["plastic_work"][-1]),
                     "broken_joints": int(res.series["broken_joints"][-1]),
                     "energy_error": float(res.series["energy_error"][-1])})
    return rows


def impact_outcome(speed: float, fracture_mode: str = "joint", contact_law: str = "hertz",
                   t_max: float = 800e-6, segment: float = 25e-6) -> dict:
    """One impact (see :func:`impact_outcomes`)."""
    return impact_outcomes([(speed, fracture_mode, contact_law)], t_max, segment)[0]


def bisect(rows, options, tol: float = TOL, per_round: int = PER_ROUND, max_rounds: int = MAX_ROUNDS,
           t_max: float = 800e-6) -> list:
    """Rounds of batched bisection inside each option's bracket: every round runs ``per_round``
    speeds evenly inside each bracket still wider than 2 ``tol``, all options' runs as one
    ensemble (:func:`impact_outcomes`), until none is. Returns the new rows (each with its
    ``round``, from 1)."""
    new = []
    for k in range(1, max_rounds + 1):
        runs = []
        for mode, law in options:
            lo, hi = bracket([r for r in rows + new if r["fracture_mode"] == mode and r["contact_law"] == law])
            if lo is None or hi is None or hi - lo <= 2.0 * tol:
                continue
            runs += [(lo + (hi - lo) * q / (per_round + 1), mode, law) for q in range(1, per_round + 1)]
        if not runs:
            break
        got = impact_outcomes(runs, t_max)
        for r in got:
            r["round"] = k
        new += got
    return new


def recht_ipson_fit(v_i, v_r, v_bl=None) -> dict:
    """Least-squares fit of v_r = a (v_i^p - v_bl^p)^(1/p) (0 below v_bl) by a grid over (v_bl, p)
    with the best a in closed form for each pair; with ``v_bl`` given, over p alone. Returns a, p,
    v_bl and the rms residual."""
    v_i, v_r = np.asarray(v_i, float), np.asarray(v_r, float)
    through = v_r > 0
    if not through.any():
        return {"a": None, "p": None, "v_bl": None, "rms": None, "note": "no perforation in the sweep"}
    lo = v_i[~through].max() if (~through).any() else 0.0
    hi = v_i[through].min()
    if v_bl is not None:
        grid = [float(v_bl)]
    else:
        grid = np.linspace(lo, hi, 201)[:-1] if hi > lo else [lo]
    best = None
    for v_bl in grid:
        for p in np.linspace(1.0, 6.0, 101):
            g = np.where(v_i > v_bl, np.maximum(v_i**p - v_bl**p, 0.0) ** (1.0 / p), 0.0)
            a = float(g @ v_r / (g @ g)) if g @ g > 0 else 0.0
            rms = float(np.sqrt(np.mean((a * g - v_r) ** 2)))
            if best is None or rms < best["rms"]:
                best = {"a": a, "p": float(p), "v_bl": float(v_bl), "rms": rms}
    best["bracket"] = [float(lo), float(hi)]
    return best


def run(out=DEFAULT_OUT, frames: int = 0, arch: str = "cpu", speeds=SPEEDS, options=OPTIONS, keep: bool = False,
        progress=None, reference: bool = False, tol: float = TOL) -> dict:
    """Run the sweep and the bisection (to ``tol`` [m/s]; 0: the sweep alone) into ``out``;
    ``reference=True`` also copies its picture to outputs/reference/."""
    tol = require_real("tol", tol, nonnegative=True)
    init(arch)
    folder = C.out_dir(out, keep)
    rows = impact_outcomes([(v, mode, law) for mode, law in options for v in speeds])
    for r in rows:
        r["round"] = 0
    sweep = {(mode, law): bracket([r for r in rows if r["fracture_mode"] == mode and r["contact_law"] == law])
             for mode, law in options}
    if tol > 0:
        rows += bisect(rows, options, tol)
    fits = {}
    for mode, law in options:
        pts = sorted((r for r in rows if r["fracture_mode"] == mode and r["contact_law"] == law),
                     key=lambda r: r["speed"])
        lo, hi = bracket(pts)
        mid = None if lo is None or hi is None else 0.5 * (lo + hi)
        fit = recht_ipson_fit([p["speed"] for p in pts], [p["residual_speed"] for p in pts], v_bl=mid)
        fit["bracket"] = [lo, hi]
        fit["sweep_bracket"] = list(sweep[(mode, law)])
        fit["rounds"] = max(p["round"] for p in pts)
        fits[f"{mode}/{law}"] = fit
    png = chart(rows, fits, options, speeds, folder)
    summary = {"scene": NAME, "tol": tol, "runs": rows, "fits": fits}
    write_json(folder, "ballistic_limit.json", summary)
    if reference:
        C.copy_to_reference([png, Path(folder) / "ballistic_limit.json"])
    return summary


def chart(rows, fits, options, speeds, folder):
    """Residual speed against impact speed with the fitted curves: ballistic_limit.png."""
    plt = C.pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    vv = np.linspace(0, max(speeds), 400)
    for k, (mode, law) in enumerate(options):
        key = f"{mode}/{law}"
        pts = [r for r in rows if r["fracture_mode"] == mode and r["contact_law"] == law]
        line, = ax.plot([p["speed"] for p in pts], [p["residual_speed"] for p in pts], "o", ms=5,
                        label=f"{key}: v_bl = " + (f"{fits[key]['v_bl']:.1f} m/s" if fits[key]["v_bl"] else "none"))
        f = fits[key]
        if f["v_bl"] is not None and f["a"] is not None:
            g = np.where(vv > f["v_bl"], np.maximum(vv ** f["p"] - f["v_bl"] ** f["p"], 0) ** (1 / f["p"]), 0)
            ax.plot(vv, f["a"] * g, "-", color=line.get_color(), lw=1)
    ax.plot(vv, vv, "k:", lw=0.8, label="v_r = v_i (no plate)")
    ax.axvline(200, color="gray", ls="--", lw=0.8)
    ax.text(212, 0.45 * max(speeds), "paper: perforates at 200 m/s", fontsize=8, color="gray", rotation=90, va="center")
    ax.set_xlabel("impact speed v_i [m/s]")
    ax.set_ylabel("residual speed v_r [m/s]")
    ax.set_title("Table 1 plate: ballistic limit per modelling option (Recht-Ipson fits)")
    ax.legend(fontsize=7, loc="upper left")
    return C.save_figure(fig, folder, "ballistic_limit.png")


def _findings(s: dict) -> list:
    """The guide's reading of the table in words; data that no longer bear its words stop the
    rewrite (scenarios/study_pages.py)."""
    fits = s["fits"]
    v = {k: f["v_bl"] for k, f in fits.items()}
    if any(x is None for x in v.values()):
        raise ValueError(f"an option found no ballistic limit: {v}")
    perforated_at_200 = [k for k in fits if any(r["speed"] <= 200.0 and r["residual_speed"] > 0 for r in s["runs"]
                                                 if f"{r['fracture_mode']}/{r['contact_law']}" == k)]
    if perforated_at_200 or min(v.values()) <= 200.0:
        raise ValueError(f"an option perforates at 200 m/s or below: {perforated_at_200}, {v}")
    modes = sorted({k.split("/")[0] for k in v})
    laws = sorted({k.split("/")[1] for k in v})
    d_mode = min(abs(v[f"{modes[0]}/{law}"] - v[f"{modes[1]}/{law}"]) for law in laws)
    d_law = max(abs(v[f"{mode}/{laws[0]}"] - v[f"{mode}/{laws[1]}"]) for mode in modes)
    if not d_mode > d_law:
        raise ValueError(f"the fracture choice no longer moves v_bl most: {v}")
    nx, ny = TABLE1["shape"]        # the scene's plate (its JSON keeps no grid)
    lo, hi = 5 * math.floor(min(v.values()) / 5), 5 * math.ceil(max(v.values()) / 5)   # to 5 m/s
    return [f"No option perforates at the paper's 200 m/s: the ballistic limit of this {nx} x "
            f"{ny} model lies between {lo} and {hi} m/s depending "
            f"on the choices, the fracture choice moving it most (joint-wise fracture opens a hole with less "
            f"plastic work than failing whole elements: the last column). The bisection gives this model's limit "
            f"to within {s['tol']:g} m/s; the ballistic study's own search on the same plate "
            f"({{doc}}`../studies/ballistic`) brackets the same limits (a test holds the default option's two "
            f"brackets to overlap); how the limit moves with the grid and with each reading of the paper is that "
            f"study's subject."]


def _sweep_fit(s: dict) -> list:
    """Why v_bl is bisected, not fitted to the sweep: the default option's free Recht-Ipson fit to
    the sweep's runs (round 0) against the bisected limit."""
    key = "joint/hertz"
    sweep = [r for r in s["runs"] if r["round"] == 0 and f"{r['fracture_mode']}/{r['contact_law']}" == key]
    free = recht_ipson_fit([r["speed"] for r in sweep], [r["residual_speed"] for r in sweep])
    v_bl = s["fits"][key]["v_bl"]
    off = round(free["v_bl"] - v_bl)
    near = sorted(r["speed"] for r in sweep if r["residual_speed"] > 0 and r["speed"] - v_bl <= 100.0)
    if off <= 0 or not near:
        raise ValueError(f"the free fit no longer lands above the bisected limit: {free['v_bl']} vs {v_bl}")
    return [f"(Fitting v_bl itself to the coarse sweep put it {off} m/s above the bisected limit for the default "
            f"options: the sweep's only perforating speeds within 100 m/s of it are "
            f"{' and '.join(f'{x:.0f}' for x in near)} m/s.)"]


def table(s: dict, which=None) -> list:
    """The ballistic-limit guide's table (docs/guides/ballistic_limit.md) as Markdown lines, from
    the scene's JSON: per option the sweep's bracket, the bisected v_bl with its bracket, the
    Recht-Ipson constants and two residual speeds; ``which`` = "findings": the guide's reading of
    it in words."""
    if which == "findings":
        return _findings(s)
    if which == "sweep_fit":
        return _sweep_fit(s)
    L = ["| fracture / contact | sweep: stopped up to / perforates from | v_bl (bisection) | Recht-Ipson a, p "
         "| residual speed at 400 / 800 m/s | plastic work at 500 m/s |",
         "|---|---|---|---|---|---|"]
    for key, f in s["fits"].items():
        mode, law = key.split("/")
        runs = [r for r in s["runs"] if r["fracture_mode"] == mode and r["contact_law"] == law]
        label = f"{mode} / {'Hertz' if law == 'hertz' else law}" + (" (default)" if key == "joint/hertz" else "")
        lo, hi = f["sweep_bracket"]
        sweep = " / ".join("none" if v is None else f"{v:.0f} m/s" for v in (lo, hi))
        lo, hi = f["bracket"]
        v_bl = "none" if f["v_bl"] is None else f"{f['v_bl']:.1f} m/s ({lo:.1f}, {hi:.1f})"
        fit = "-" if f["a"] is None else f"{f['a']:.2f}, {f['p']:.2f}"
        at = {r["speed"]: r["residual_speed"] for r in runs}
        res = " / ".join(f"{at[v]:.0f}" if v in at else "-" for v in (400.0, 800.0))
        work = {r["speed"]: r["plastic_work"] for r in runs}
        w500 = f"{work[500.0]:.0f} J" if 500.0 in work else "-"
        L.append(f"| {label} | {sweep} | {v_bl} | {fit} | {res} m/s | {w500} |")
    return L


def report(s: dict) -> str:
    L = [f"{NAME}: ballistic limit by bisection (to {s['tol']:g} m/s), Recht-Ipson v_r = a (v_i^p - v_bl^p)^(1/p)"]
    for key, f in s["fits"].items():
        lo, hi = f["bracket"]
        if hi is None:
            L.append(f"  {key:15s}: no perforation up to {max(r['speed'] for r in s['runs']):.0f} m/s")
        elif lo is None:
            L.append(f"  {key:15s}: perforation already at {hi:.0f} m/s, the sweep's lowest speed")
        else:
            fit = "" if f["a"] is None else f", a = {f['a']:.3f}, p = {f['p']:.2f}, rms {f['rms']:.1f} m/s"
            L.append(f"  {key:15s}: v_bl = {f['v_bl']:.1f} m/s (stopped at {lo:.1f}, through at {hi:.1f} m/s, "
                     f"{f['rounds']} bisection rounds){fit}")
    stopped200 = [r for r in s["runs"] if r["speed"] == 200]
    for r in stopped200:
        L.append(f"  200 m/s with {r['fracture_mode']}/{r['contact_law']}: {r['outcome']}"
                 + (f", residual {r['residual_speed']:.0f} m/s" if r["outcome"] == "perforation" else ""))
    return "\n".join(L)


def main(argv=None):
    p = C.parser(NAME, DESCRIPTION, DEFAULT_OUT, None)   # a sweep writes no frames
    p.add_argument("--speeds", type=float, nargs="+", default=list(SPEEDS), help="impact speeds [m/s]")
    p.add_argument("--options", nargs="+", default=[f"{m}/{c}" for m, c in OPTIONS],
                   help="fracture_mode/contact_law pairs, e.g. joint/hertz element/linear")
    p.add_argument("--tol", type=float, default=TOL,
                   help=f"bisect each bracket to this half-width [m/s] (default {TOL:g}; 0: the sweep alone)")
    args = p.parse_args(argv)
    C.require_positive(p, "--speeds", args.speeds, "m/s each")
    if not args.tol >= 0 or args.tol == float("inf"):
        p.error(f"--tol must be >= 0 m/s and finite, got {args.tol}")
    opts = []
    for o in args.options:
        mode, _, law = o.partition("/")
        if mode not in ("joint", "element") or law not in ("hertz", "linear"):
            p.error(f"--options {o!r}: use fracture_mode/contact_law with joint|element and hertz|linear")
        opts.append((mode, law))
    summary = run(args.out, 0, args.arch, tuple(args.speeds), tuple(opts), keep=args.keep,
                  progress=False if args.no_progress else None, reference=args.reference, tol=args.tol)
    print(report(summary))
    return summary
