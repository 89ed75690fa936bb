"""The ballistic limit as it is measured: bracketed and bisected in ensemble batches, the
Recht-Ipson fit of the residual speeds, and V50 from runs with scattered inputs.

    from taichi_dem import ballistic
    from taichi_dem.studies.ballistic import table1_row

    lim = ballistic.limit(table1_row, speeds=(50.0, 800.0), tol=2.0, t_end=800e-6, grid=21)
    lim["v_bl"], lim["bracket"], lim["a"], lim["p"]

    rows = sweep.sample(40, seed=0, speed=sweep.uniform(0.85 * lim["v_bl"], 1.15 * lim["v_bl"]),
                        yield_stress=sweep.normal(505e6, cov=0.05), grid=21)
    fit = ballistic.v50(sweep.run(table1_row, rows, t_end=800e-6))
    fit["v50"], fit["ci95"], fit["sigma"], fit["v10"], fit["v90"]

A run perforates when its outcome is "perforation" (see :func:`taichi_dem.run.stop.ball_outcome`);
"stopped" counts as not perforated. A run still "embedded" at t_end (the ball neither through nor
moving back) is continued until it is decided, up to ``max_t_end`` (default 10 t_end); one still
embedded there is undecided: it bounds no bracket, and v50 counts it as not perforated.
"""
from __future__ import annotations

import argparse
import math
from typing import Callable, Mapping, Optional, Sequence

import numpy as np

from . import sweep
from .scenes._common import pyplot, save_figure
from .scenes.ball_impact import TABLE1, table1_case
from .._checks import require_int, require_real
from ..backend import init

MODELS = ("probit", "logit")
CHI2_95_1 = 3.841458820694124      # chi-square quantile 0.95, 1 degree of freedom
CHI2_95_2 = 5.991464547107979      # ... 2 degrees of freedom (the band of the curve)


def table1_row(speed: float, fracture_mode: str = "joint", contact_law: str = "hertz", grid: int = 21,
               offset_x: float = 0.0, offset_y: float = 0.0, yield_stress: Optional[float] = None,
               fracture_strain: Optional[float] = None, element_mass: str = "tributary",
               failed_elements: str = "meet_ball", twisting: str = "elastic", kinematics: str = "small",
               fracture_toughness: Optional[float] = None, section: str = "layered"):
    """The Table 1 impact as a sweep's make_case: scalar parameters only (``grid`` nodes a side;
    the impact point moved by ``offset_x``, ``offset_y`` [m]; Table 1's yield stress and fracture
    strain unless given; fracture_toughness: G_c [J/m^2], the fracture rule with a length scale in
    place of the strain rule; element_mass, failed_elements, twisting: the Case's readings;
    kinematics: "small" (the paper's) or "von_karman" (membrane action); section: "layered",
    "stress_resultant" or "resultant", the von Karman links (see :class:`~taichi_dem.Case`))."""
    grid = require_int("grid", grid, low=3)
    return table1_case(speed, fracture_mode=fracture_mode, contact_law=contact_law, shape=(grid, grid),
                       offset_x=offset_x, offset_y=offset_y, yield_stress=yield_stress,
                       fracture_strain=fracture_strain, fracture_toughness=fracture_toughness,
                       element_mass=element_mass,
                       failed_elements=failed_elements, twisting=twisting, kinematics=kinematics,
                       section=section)


def _perforated(run: Mapping) -> bool:
    return run.get("outcome") == "perforation"


def _ok_runs(runs, speed_key):
    good = []
    for k, r in enumerate(runs):
        if not isinstance(r, Mapping):
            raise TypeError(f"runs[{k}] must be a dict (a sweep row), got {r!r}")
        if r.get("error"):
            continue
        if speed_key not in r or "outcome" not in r:
            raise ValueError(f"runs[{k}] has no {speed_key!r} or 'outcome': {sorted(r)}")
        good.append(r)
    return good


# ------------------------------------------------------------------------------ Recht-Ipson fit
def recht_ipson_curve(v, a, p, v_bl):
    """v_r = a (v^p - v_bl^p)^(1/p) above v_bl, 0 below."""
    v = np.asarray(v, float)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        ratio = np.where(v > v_bl, v_bl / np.where(v > 0, v, 1.0), 1.0)
        g = np.where(v > v_bl, v * np.maximum(1.0 - ratio**p, 0.0) ** (1.0 / p), 0.0)
    return a * g


def recht_ipson(v_i, v_r, v_bl: float) -> dict:
    """Nonlinear least squares (SciPy) of v_r = a (v_i^p - v_bl^p)^(1/p) over (a, p) with v_bl
    given, on the perforating runs (v_r > 0, v_i > v_bl). Returns a, p, rms [m/s] and n."""
    from scipy.optimize import least_squares

    v_i, v_r = np.asarray(v_i, float), np.asarray(v_r, float)
    use = (v_r > 0) & (v_i > v_bl)
    n = int(use.sum())
    if n < 2:
        return {"a": None, "p": None, "rms": None, "n": n,
                "note": f"{n} perforating run(s) above v_bl: the fit needs at least 2"}
    v, r = v_i[use], v_r[use]

    def resid(x):
        return recht_ipson_curve(v, x[0], x[1], v_bl) - r

    best = None
    for p0 in (1.5, 2.0, 3.0, 5.0):
        g = recht_ipson_curve(v, 1.0, p0, v_bl)
        a0 = float(g @ r / (g @ g)) if g @ g > 0 else 1.0
        sol = least_squares(resid, x0=[max(a0, 1e-3), p0], bounds=([1e-6, 0.5], [10.0, 50.0]), x_scale="jac")
        if best is None or sol.cost < best.cost:
            best = sol
    a, p = (float(x) for x in best.x)
    return {"a": a, "p": p, "rms": float(np.sqrt(np.mean(best.fun**2))), "n": n}


# -------------------------------------------------------------------------------- bracketing
def bracket(runs, speed_key: str = "speed"):
    """(highest stopped speed below the lowest perforating one, lowest perforating speed). Runs
    still "embedded" at max_t_end are undecided and bound nothing."""
    perf = sorted(r[speed_key] for r in runs if _perforated(r))
    stopped = sorted(r[speed_key] for r in runs if r.get("outcome") == "stopped")
    if not perf:
        return (stopped[-1] if stopped else None), None
    hi = perf[0]
    below = [v for v in stopped if v < hi]
    return (below[-1] if below else None), hi


def _speeds(vs) -> str:
    """Speeds as the notes list them: sorted, to 0.1 m/s."""
    return ", ".join(f"{v:.1f}" for v in sorted(vs))


def limit(make_case: Callable, speeds=(50.0, 800.0), tol: float = 1.0, *, t_end: float,
          per_round: Optional[int] = None, max_rounds: int = 40, speed_key: str = "speed",
          measure: Optional[Callable] = None, stop: Optional[Callable] = None, out=None,
          executor: str = "local", scheduler=None, progress=None, samples: Optional[int] = 200,
          ensemble=None, max_t_end: Optional[float] = None, checkpoint_dir=None,
          unstable_retries: int = sweep.UNSTABLE_RETRIES, **fixed_row) -> dict:
    """The ballistic limit v_bl of ``make_case(speed=v, **fixed_row)`` between ``speeds = (lo, hi)``.

    A coarse batch of ``per_round`` speeds from lo to hi brackets it; then each round runs one
    ensemble of ``per_round`` speeds evenly inside the bracket (batched bisection) until the
    bracket is at most 2 ``tol`` wide. Returns ``v_bl`` (the bracket's midpoint), ``bracket``
    (highest stopped speed, lowest perforating speed), ``runs`` (every sweep row, by speed),
    ``rounds``, the Recht-Ipson fit ``a``, ``p``, ``rms`` of the perforating runs (with v_bl
    fixed), ``note`` (None, or what limits the result: no perforation up to hi, perforation
    already at lo, a stopped run above a perforating one, runs still undecided at max_t_end, runs
    not run again) and ``not_rerun``: the rows of runs that went unstable in a round whose other
    runs had already narrowed the bracket to 2 ``tol``, so they were not run again at a smaller
    step (their reruns are the slowest runs of a search: their speeds are nearest v_bl); they are
    not stored in ``out``.

    t_end:     each run's first window [s]; a run still "embedded" there is continued from where
               it is (2, 4, 8 t_end, ...) until it is decided, up to ``max_t_end`` [s] (None: 10
               t_end; t_end: no continuation). One still embedded at max_t_end is undecided: its
               row's ``t`` is max_t_end, it bounds nothing, and ``note`` counts it.
    The remaining keywords are sweep.run's (``out`` makes the search resumable: a rerun finds its
    runs there; ``checkpoint_dir`` lets a batch whose worker died resume from its last window; a
    run that goes unstable runs again with half its step, up to ``unstable_retries`` times). A
    run still unstable then stops the search with its error.
    """
    if not isinstance(speeds, (tuple, list)) or len(speeds) != 2:
        raise ValueError(f"speeds = {speeds!r}: give (lo, hi), the speeds [m/s] that bracket the search")
    lo = require_real("speeds[0]", speeds[0], nonnegative=True)
    hi = require_real("speeds[1]", speeds[1], positive=True)
    if not hi > lo:
        raise ValueError(f"speeds = {speeds!r}: needs lo < hi")
    tol = require_real("tol", tol, positive=True)
    if per_round is None:
        per_round = 5
    per_round = require_int("per_round", per_round, low=2)
    max_rounds = require_int("max_rounds", max_rounds, low=0)
    t_end = require_real("t_end", t_end, positive=True)
    cap = sweep.check_max_t_end(max_t_end, t_end)
    if speed_key in fixed_row:
        raise ValueError(f"{speed_key}={fixed_row[speed_key]!r} is given as a fixed value; limit() varies it")
    opts = dict(t_end=t_end, measure=measure, stop=stop, out=out, executor=executor, scheduler=scheduler,
                batch=per_round, progress=progress, samples=samples, ensemble=ensemble, max_t_end=cap,
                checkpoint_dir=checkpoint_dir, unstable_retries=unstable_retries)

    runs: list = []
    skipped: list = []   # went unstable, not run again: the bracket was narrow enough without them

    def rerun_if(rows_now):
        """Are the reruns of this round's unstable cases needed, or is the bracket already at most
        2 tol wide without them?"""
        b = bracket(runs + [r for r in rows_now if not r.get("error") and "outcome" in r], speed_key)
        return not (b[0] is not None and b[1] is not None and b[1] - b[0] <= 2 * tol)

    def batch(vs):
        rows = [{**fixed_row, speed_key: float(v)} for v in vs]
        got = sweep.run(make_case, rows, rerun_if=rerun_if, **opts)
        left_out = [sweep.NOT_RERUN in (r.get("error") or "") for r in got]
        skipped.extend(r for r, x in zip(got, left_out) if x)
        got = [r for r, x in zip(got, left_out) if not x]
        bad = [r for r in got if r.get("error")]
        if bad:
            raise ValueError(f"the case at {speed_key} = {bad[0][speed_key]!r} failed: {bad[0]['error']}")
        return got

    runs += batch(np.linspace(lo, hi, per_round))
    rounds = 0
    b_lo, b_hi = bracket(runs, speed_key)
    stuck = False
    while b_lo is not None and b_hi is not None and b_hi - b_lo > 2 * tol and rounds < max_rounds:
        runs += batch(np.linspace(b_lo, b_hi, per_round + 2)[1:-1])
        rounds += 1
        before = (b_lo, b_hi)
        b_lo, b_hi = bracket(runs, speed_key)
        if (b_lo, b_hi) == before:      # every run inside was undecided (embedded at max_t_end)
            stuck = True
            break
    runs.sort(key=lambda r: r[speed_key])
    notes = []
    embedded = [r[speed_key] for r in runs if r.get("outcome") == "embedded"]
    if b_hi is None:
        notes.append(f"no perforation up to {hi:g} m/s: v_bl > {hi:g}")
    elif b_lo is None:
        notes.append(f"no stopped run below the perforation at {b_hi:g} m/s: v_bl < {b_hi:g}")
    elif stuck:
        notes.append(f"the bracket stopped narrowing at {b_hi - b_lo:.3g} m/s: the runs inside it are "
                     f"undecided at max_t_end = {cap:g} s")
    elif b_hi - b_lo > 2 * tol:
        notes.append(f"max_rounds = {max_rounds} reached with the bracket {b_hi - b_lo:.3g} m/s wide")
    if embedded:
        notes.append(f"{len(embedded)} run(s) undecided at the cap max_t_end = {cap:g} s, still embedded "
                     f"(at {_speeds(embedded)} m/s): a longer max_t_end decides them")
    if skipped:
        notes.append(f"{len(skipped)} run(s) went unstable at their step and were not run again at a smaller "
                     f"one, the bracket being narrow enough without them (at "
                     f"{_speeds([r[speed_key] for r in skipped])} m/s)")
    note = "; ".join(notes) or None
    above = [r[speed_key] for r in runs if r.get("outcome") == "stopped" and b_hi is not None and r[speed_key] > b_hi]
    if above:
        note = ((note + "; ") if note else "") + \
            f"not monotone: no perforation at {_speeds(above)} m/s, above the " \
            f"perforation at {b_hi:.1f} m/s"
    v_bl = 0.5 * (b_lo + b_hi) if b_lo is not None and b_hi is not None else None
    out_d = {"v_bl": v_bl, "bracket": [b_lo, b_hi], "tol": tol, "rounds": rounds, "runs": runs, "note": note,
             "not_rerun": sorted(skipped, key=lambda r: r[speed_key])}
    if v_bl is not None:
        fit = recht_ipson([r[speed_key] for r in runs], [r.get("residual_speed", 0.0) or 0.0 for r in runs], v_bl)
    else:
        fit = {"a": None, "p": None, "rms": None, "n": 0}
    out_d.update({k: fit.get(k) for k in ("a", "p", "rms")}, recht_ipson_runs=fit["n"])
    return out_d


# ------------------------------------------------------------------------------------------ V50
def _logcdf(model):
    from scipy.special import log_ndtr

    if model == "probit":
        return log_ndtr
    return lambda z: -np.logaddexp(0.0, -z)


def _ppf(model, q):
    from scipy.special import ndtri

    return float(ndtri(q)) if model == "probit" else math.log(q / (1.0 - q))


def _nll(v, y, logcdf, v50, log_s):
    z = (v - v50) / math.exp(log_s)
    return -float(np.sum(np.where(y, logcdf(z), logcdf(-z))))


def v50(runs: Sequence[Mapping], model: str = "probit", *, speed_key: str = "speed") -> dict:
    """Maximum-likelihood fit of P(perforation | v) = F((v - V50) / sigma) to perforate / not
    against speed, F the standard normal CDF ("probit") or the logistic function ("logit").

    Returns ``v50``, ``sigma`` (the normal's standard deviation; for "logit" the logistic scale s,
    whose standard deviation is s pi / sqrt 3), ``ci95`` (the likelihood-ratio 95 % interval of
    V50: where twice the profile log-likelihood drop stays below the chi-square(1) quantile),
    ``v10``, ``v90`` (speeds with 10 % and 90 % probability), ``n``, ``perforated``, ``loglik``,
    ``model`` and ``note``. Rows with an error are left out. Completely separated outcomes (every
    run below some speed stopped, every one above perforated) have no finite sigma: then sigma = 0,
    v50 is the middle of the gap and ci95 the gap itself.
    """
    from scipy.optimize import brentq, minimize, minimize_scalar

    if model not in MODELS:
        raise ValueError(f"model = {model!r}; allowed: {list(MODELS)}")
    if isinstance(runs, Mapping):
        raise TypeError("runs must be a list of sweep rows (dicts), got one dict")
    given = list(runs)
    runs = _ok_runs(given, speed_key)
    if not runs:
        raise ValueError(f"runs is empty (or every run failed): got {len(given)} run(s), none with a speed and an "
                         f"outcome; v50 needs runs with a speed and an outcome")
    v = np.array([float(r[speed_key]) for r in runs])
    y = np.array([_perforated(r) for r in runs])
    n, k = len(v), int(y.sum())
    base = {"model": model, "n": n, "perforated": k}
    if k == 0 or k == n:
        raise ValueError(f"v50 needs both outcomes: {'every one' if k else 'none'} of the {n} runs perforated "
                         f"(speeds {v.min():g} to {v.max():g} m/s); add runs {'below' if k else 'above'} them")
    if v[~y].max() < v[y].min():
        lo, hi = float(v[~y].max()), float(v[y].min())
        mid = 0.5 * (lo + hi)
        return {**base, "v50": mid, "sigma": 0.0, "ci95": [lo, hi], "v10": mid, "v90": mid, "loglik": 0.0,
                "note": "completely separated outcomes: sigma is 0 (no overlap of stopped and perforating speeds)"}
    logcdf = _logcdf(model)
    scale = float(np.std(v)) or 1.0
    x0 = [0.5 * (v[~y].max() + v[y].min()), math.log(0.5 * scale)]
    best = None
    for start in (x0, [float(np.median(v)), math.log(scale)]):
        sol = minimize(lambda x: _nll(v, y, logcdf, x[0], x[1]), start, method="Nelder-Mead",
                       options={"xatol": 1e-9 * scale, "fatol": 1e-12, "maxiter": 20000})
        if best is None or sol.fun < best.fun:
            best = sol
    m50, log_s = float(best.x[0]), float(best.x[1])
    nll_min = float(best.fun)
    s = math.exp(log_s)

    def profile(c):
        r = minimize_scalar(lambda ls: _nll(v, y, logcdf, c, ls), bounds=(log_s - 12.0, log_s + 8.0),
                            method="bounded", options={"xatol": 1e-10})
        return 2.0 * (min(r.fun, _nll(v, y, logcdf, c, log_s)) - nll_min) - CHI2_95_1

    ci = []
    for sign in (-1.0, 1.0):
        step, inner, outer = max(s, 1e-6 * scale), m50, None
        for _ in range(60):
            cand = m50 + sign * step
            if profile(cand) > 0:
                outer = cand
                break
            inner, step = cand, 2.0 * step
        ci.append(float(brentq(profile, min(inner, outer), max(inner, outer), xtol=1e-9 * scale))
                  if outer is not None else (-math.inf if sign < 0 else math.inf))
    return {**base, "v50": m50, "sigma": s, "ci95": ci, "v10": m50 + s * _ppf(model, 0.1),
            "v90": m50 + s * _ppf(model, 0.9), "loglik": -nll_min, "note": None}


def probability_band(runs, fit: Mapping, speeds, *, speed_key: str = "speed", n_grid: int = 61):
    """(P, lower, upper) of perforation at ``speeds``: the fitted curve and the envelope of the
    curves whose (V50, sigma) lie in the joint likelihood-ratio 95 % region."""
    model = fit["model"]
    vv = np.asarray(speeds, float)
    cdf = (lambda z: np.exp(_logcdf(model)(z)))
    if not fit["sigma"]:
        p = (vv > fit["v50"]).astype(float)
        lo, hi = fit["ci95"]
        return p, (vv > hi).astype(float), (vv > lo).astype(float)
    runs = _ok_runs(list(runs), speed_key)
    v = np.array([float(r[speed_key]) for r in runs])
    y = np.array([_perforated(r) for r in runs])
    logcdf = _logcdf(model)
    m, s = fit["v50"], fit["sigma"]
    nll_min = -fit["loglik"]
    width = (fit["ci95"][1] - fit["ci95"][0]) if np.all(np.isfinite(fit["ci95"])) else 4 * s
    p = cdf((vv - m) / s)
    lower, upper = p.copy(), p.copy()
    for c in np.linspace(m - 1.5 * width, m + 1.5 * width, n_grid):
        for ls in np.linspace(math.log(s) - 2.5, math.log(s) + 2.5, n_grid):
            if 2.0 * (_nll(v, y, logcdf, c, ls) - nll_min) <= CHI2_95_2:
                q = cdf((vv - c) / math.exp(ls))
                lower, upper = np.minimum(lower, q), np.maximum(upper, q)
    return p, lower, upper


# ---------------------------------------------------------------------------------- reporting
def report_table(runs, *, speed_key: str = "speed") -> str:
    """The test report: one line per run (speed, outcome, residual speed), by speed."""
    lines = [f"{'speed [m/s]':>12}  {'outcome':<12}  {'residual speed [m/s]':>20}"]
    for r in sorted(runs, key=lambda r: r[speed_key]):
        if r.get("error"):
            lines.append(f"{r[speed_key]:12.2f}  {'error':<12}  {r['error']}")
        else:
            lines.append(f"{r[speed_key]:12.2f}  {r['outcome']:<12}  {r.get('residual_speed') or 0.0:20.2f}")
    return "\n".join(lines)


def chart(entries: Mapping[str, Mapping], folder, name: str = "ballistic_limit.png", *, speed_key: str = "speed"):
    """ballistic_limit.png: residual speed against impact speed with the Recht-Ipson curves (left)
    and, where there are scattered runs, the probability of perforation with its 95 % band and the
    runs as ticks (right). ``entries``: option -> {"limit": limit() dict, "v50": v50() dict or
    None, "scatter_runs": rows}."""
    plt = pyplot()
    has_p = any(e.get("v50") for e in entries.values())
    fig, axes = plt.subplots(1, 2 if has_p else 1, figsize=(13 if has_p else 7, 4.6), squeeze=False)
    ax = axes[0, 0]
    all_v = [r[speed_key] for e in entries.values() for r in e["limit"]["runs"] + e.get("scatter_runs", [])]
    vmax = max(all_v) if all_v else 1.0
    vv = np.linspace(0.0, vmax, 400)
    for key, e in entries.items():
        lim = e["limit"]
        pts = [r for r in lim["runs"] if not r.get("error")]
        label = f"{key}: v_bl = {lim['v_bl']:.1f} m/s" if lim["v_bl"] is not None else f"{key}: no v_bl"
        line, = ax.plot([r[speed_key] for r in pts], [r.get("residual_speed") or 0.0 for r in pts], "o", ms=4,
                        label=label)
        if lim.get("a") is not None:
            ax.plot(vv, recht_ipson_curve(vv, lim["a"], lim["p"], lim["v_bl"]), "-", lw=1, color=line.get_color())
        if lim["v_bl"] is not None:
            ax.axvspan(*lim["bracket"], color=line.get_color(), alpha=0.15)
    ax.plot(vv, vv, "k:", lw=0.8, label="v_r = v_i (no plate)")
    ax.set_xlabel("impact speed v_i [m/s]")
    ax.set_ylabel("residual speed v_r [m/s]")
    ax.set_title("Residual speed and Recht-Ipson fits")
    # legends under the plots: over the data they would hide the steep part of the curves
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2, frameon=False)
    if has_p:
        ax = axes[0, 1]
        for key, e in entries.items():
            fit, runs = e.get("v50"), e.get("scatter_runs", [])
            if not fit:
                continue
            sp = np.array([r[speed_key] for r in runs if not r.get("error")])
            grid_v = np.linspace(sp.min() - 0.1 * np.ptp(sp), sp.max() + 0.1 * np.ptp(sp), 300)
            p, lo, hi = probability_band(runs, fit, grid_v, speed_key=speed_key)
            line, = ax.plot(grid_v, p, "-", label=f"{key}: V50 = {fit['v50']:.1f} m/s "
                                                  f"[{fit['ci95'][0]:.1f}, {fit['ci95'][1]:.1f}]")
            ax.fill_between(grid_v, lo, hi, color=line.get_color(), alpha=0.2)
            yy = np.array([_perforated(r) for r in runs if not r.get("error")], float)
            ax.plot(sp, yy, "|", ms=12, color=line.get_color())
        ax.set_ylim(-0.05, 1.05)
        ax.set_xlabel("impact speed v_i [m/s]")
        ax.set_ylabel("probability of perforation")
        ax.set_title("V50: probit fit, 95 % likelihood-ratio band; runs as ticks")
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2, frameon=False)
    fig.tight_layout()
    return save_figure(fig, folder, name)


# ------------------------------------------------------------------------------ the study (CLI)
OPTIONS = ("joint/hertz", "element/hertz", "joint/linear", "element/linear")
# the readings of an option's optional third part (joined with "+"): the Case options they set
READING_WORDS = {"sphere": ("element_mass", "sphere"), "vanish": ("failed_elements", "vanish"),
                 "plastic-twist": ("twisting", "plastic")}
SCATTER_KEYS = ("offset", "yield", "fracture")
DEFAULT_OUT = "outputs/ballistic_sweep"


def parse_options(text: str) -> list[tuple]:
    """'joint/hertz,element/linear' -> [("joint", "hertz"), ("element", "linear")]; an optional third
    part names readings of the paper, joined with "+": 'element/hertz/vanish+sphere' ->
    ("element", "hertz", "vanish+sphere") (sphere: element_mass="sphere"; vanish:
    failed_elements="vanish", element fracture only; plastic-twist: twisting="plastic")."""
    opts = []
    for item in [t.strip() for t in str(text).split(",") if t.strip()]:
        mode, _, rest = item.partition("/")
        law, _, readings = rest.partition("/")
        if mode not in ("joint", "element") or law not in ("hertz", "linear"):
            raise ValueError(f"--options {item!r}: use fracture_mode/contact_law[/readings], fracture_mode one of "
                             f"joint, element and contact_law one of hertz, linear (e.g. joint/hertz,element/hertz)")
        if not readings:
            opts.append((mode, law))
            continue
        words = readings.split("+")
        bad = [w for w in words if w not in READING_WORDS]
        if bad or len(set(words)) != len(words):
            raise ValueError(f"--options {item!r}: the readings after the second '/' are {list(READING_WORDS)}, "
                             f"each at most once, joined with '+' (e.g. element/hertz/vanish+sphere)")
        if "vanish" in words and mode != "element":
            raise ValueError(f"--options {item!r}: vanish (failed elements no longer meet the ball) needs "
                             f"element fracture (element/...)")
        opts.append((mode, law, "+".join(words)))
    if not opts:
        raise ValueError(f"--options {text!r} names no option (e.g. joint/hertz,element/hertz)")
    return opts


def option_row(option) -> dict:
    """The fixed row keys of an option tuple of :func:`parse_options`."""
    row = {"fracture_mode": option[0], "contact_law": option[1]}
    if len(option) > 2:
        for word in option[2].split("+"):
            key, value = READING_WORDS[word]
            row[key] = value
    return row


def parse_scatter(text: Optional[str]) -> dict:
    """'offset=cell,yield=0.05,fracture=0.1' -> {"offset": 1.0 (cells), "yield": 0.05, "fracture": 0.1}:
    the impact point uniform within ``offset`` cells around the centre ("cell" = 1), yield stress
    and fracture strain normal with those coefficients of variation."""
    if text is None:
        return {}
    out = {}
    for item in [t.strip() for t in str(text).split(",") if t.strip()]:
        key, eq, val = item.partition("=")
        if key not in SCATTER_KEYS or not eq:
            raise ValueError(f"--scatter {item!r}: use key=value with keys {list(SCATTER_KEYS)}, e.g. "
                             f"offset=cell,yield=0.05,fracture=0.1")
        if key == "offset" and val == "cell":
            out[key] = 1.0
            continue
        try:
            x = float(val)
        except ValueError:
            raise ValueError(f"--scatter {item!r}: {val!r} is not a number"
                             + (" (or 'cell')" if key == "offset" else "")) from None
        if not (math.isfinite(x) and x >= 0):
            what = "cells" if key == "offset" else "coefficient of variation"
            raise ValueError(f"--scatter {item!r}: the {what} must be >= 0, got {x!r}")
        out[key] = x
    if not out:
        raise ValueError(f"--scatter {text!r} names nothing to scatter (keys {list(SCATTER_KEYS)})")
    return out


#: the scatter of the Table 1 studies' V50 runs (a ``scatter`` for :func:`scatter_rows`): impact point
#: uniform within one cell around the centre, yield stress cov 5 %, fracture strain cov 10 %
TABLE1_SCATTER = {"offset": 1.0, "yield": 0.05, "fracture": 0.1}


def scatter_rows(n: int, seed: int, scatter: Mapping, v_bl: float, spread: float, fixed: Mapping) -> list[dict]:
    """Randomised rows around the speed v_bl: speed uniform in v_bl (1 -/+ spread), impact point uniform
    within the asked cells around the centre, yield stress and fracture strain normal with the asked
    coefficients of variation about Table 1's."""
    dx = TABLE1["size"] / (fixed["grid"] - 1)
    dists = {"speed": sweep.uniform(v_bl * (1.0 - spread), v_bl * (1.0 + spread))}
    if scatter.get("offset"):
        half = 0.5 * scatter["offset"] * dx
        dists["offset_x"] = sweep.uniform(-half, half)
        dists["offset_y"] = sweep.uniform(-half, half)
    if scatter.get("yield"):
        dists["yield_stress"] = sweep.normal(TABLE1["yield_stress"], cov=scatter["yield"])
    if scatter.get("fracture"):
        dists["fracture_strain"] = sweep.normal(TABLE1["fracture_strain"], cov=scatter["fracture"])
    return sweep.sample(n, seed, **dists, **fixed)


def scattered_runs(make_case, n, seed, scatter, v_bl, spread, fixed, per_round, sweep_opts) -> list[dict]:
    """``n`` randomised runs in batches of ``per_round``, the speeds of each batch uniform within
    +/- ``spread`` of a centre that follows the outcomes (an up-and-down design): it starts at v_bl
    (found with the impact at the centre node, which the grid makes special), moves up by the
    window's half-width while no run has perforated, down while every run has, and then sits at
    the current V50 estimate with a half-width of 3 sigma (between 2 % of v_bl and ``spread``). Deterministic given the stored outcomes, so a rerun resumes it."""
    done: list = []
    centre, half = float(v_bl), spread * float(v_bl)
    k = 0
    while len(done) < n:
        m = min(per_round, n - len(done))
        rows = scatter_rows(m, seed * 100003 + k, scatter, centre, half / centre, fixed)
        got = sweep.run(make_case, rows, batch=per_round, **sweep_opts)
        done += got
        k += 1
        ok = [r for r in done if not r.get("error")]
        hits = sum(_perforated(r) for r in ok)
        if hits == 0:
            centre += half
        elif hits == len(ok):
            centre = max(centre - half, 0.5 * half)
        else:
            fit = v50(ok)
            centre = float(np.clip(fit["v50"], min(r["speed"] for r in ok), max(r["speed"] for r in ok)))
            # the window narrows to about 3 sigma (or the gap between the outcomes) once both are seen
            width = 3.0 * fit["sigma"] if fit["sigma"] > 0 else fit["ci95"][1] - fit["ci95"][0]
            half = float(np.clip(width, 0.02 * v_bl, spread * v_bl))
    return done


def study(out=DEFAULT_OUT, options=(("joint", "hertz"),), grid: int = 21, runs: Optional[int] = None,
          scatter: Optional[Mapping] = None, seed: int = 0, executor: str = "local", scheduler=None,
          speeds=(50.0, 800.0), tol: float = 2.0, per_round: Optional[int] = None, t_end: float = 800e-6,
          spread: float = 0.15, progress=None, samples: int = 200, ensemble=None,
          make_case: Callable = table1_row, max_t_end: Optional[float] = None, checkpoint_dir=None) -> dict:
    """The ballistic limit of the Table 1 plate per modelling option and, with ``scatter``, V50 from
    ``runs`` randomised impacts per option. Writes into ``out``: runs.csv (every run; a rerun with the
    same ``out`` resumes from it), ballistic_limit.json, ballistic_limit.png and test_report.txt.
    A run undecided at ``t_end`` continues up to ``max_t_end`` (None: 10 t_end), see :func:`limit`.
    checkpoint_dir: the batches' checkpoints (see :func:`taichi_dem.studies.sweep.run`)."""
    from ..io.export import atomic_write, prepare_out_dir, provenance, register_output, write_json

    grid = require_int("grid", grid, low=3)
    scatter = dict(scatter or {})
    if runs is not None:
        runs = require_int("runs", runs, low=2)
        if not scatter:
            raise ValueError("runs = %d needs scatter (identical inputs give identical runs); e.g. "
                             "--scatter offset=cell,yield=0.05,fracture=0.1" % runs)
    if scatter and runs is None:
        runs = 40
    spread = require_real("spread", spread, positive=True, high=1.0, high_open=True)
    t_end = require_real("t_end", t_end, positive=True)
    max_t_end = sweep.check_max_t_end(max_t_end, t_end)
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise TypeError(f"seed must be an integer, got {seed!r}")
    if executor not in sweep.EXECUTORS:
        raise ValueError(f"executor = {executor!r}; allowed: {list(sweep.EXECUTORS)}")
    if executor == "local" and scheduler is not None:
        raise ValueError(f"scheduler = {scheduler!r} is only for executor='dask'")
    client, owned = None, []
    if executor == "dask":
        # before anything is written: a scheduler that does not answer is an error with no files
        client, owned = sweep.connect(scheduler)     # one cluster for every round of every option
    try:
        folder = prepare_out_dir(out, overwrite=True)   # runs.csv is not in the manifest: it stays for resume
    except BaseException:
        for thing in owned:
            thing.close()
        raise
    csv_path = folder / "runs.csv"
    common = dict(t_end=t_end, out=csv_path, executor=executor, scheduler=client, progress=progress,
                  samples=samples, ensemble=ensemble, max_t_end=max_t_end, checkpoint_dir=checkpoint_dir)
    summary, entries = {"grid": grid, "t_end": t_end, "max_t_end": max_t_end, "speeds": list(speeds), "tol": tol,
                        "scatter": scatter,
                        "runs": runs, "seed": seed, "options": {}}, {}
    try:
        for option in options:
            key = "/".join(option)
            fixed = {**option_row(option), "grid": grid}
            lim = limit(make_case, speeds, tol, per_round=per_round, **common, **fixed)
            entry = {k: lim[k] for k in ("v_bl", "bracket", "a", "p", "rms", "rounds", "note")}
            entry["runs"] = len(lim["runs"])
            e = {"limit": lim, "v50": None, "scatter_runs": []}
            if scatter and lim["v_bl"] is not None:
                got = scattered_runs(make_case, runs, seed, scatter, lim["v_bl"], spread, fixed,
                                     per_round or 5, common)
                e["scatter_runs"] = got
                try:
                    fit = v50(got)
                except ValueError as exc:
                    fit = None
                    entry["v50_note"] = str(exc)
                if fit:
                    e["v50"] = fit
                    entry.update({k: fit[k] for k in ("v50", "ci95", "sigma", "v10", "v90")})
                    entry["v50_note"] = fit["note"]
            summary["options"][key] = entry
            entries[key] = e
    finally:
        for thing in owned:
            thing.close()
    summary["provenance"] = provenance()
    write_json(folder, "ballistic_limit.json", summary)
    chart(entries, folder)
    text = []
    for key, e in entries.items():
        text += [f"== {key}: bisection runs", report_table(e["limit"]["runs"])]
        if e["scatter_runs"]:
            text += [f"== {key}: scattered runs", report_table(e["scatter_runs"])]
    with atomic_write(register_output(folder, "test_report.txt")) as fh:
        fh.write("\n".join(text) + "\n")
    summary["out"] = str(folder)
    return summary


def report(summary: Mapping) -> str:
    L = [f"ballistic limit of the Table 1 plate ({summary['grid']} x {summary['grid']} nodes):"]
    for key, e in summary["options"].items():
        if e["v_bl"] is None:
            L.append(f"  {key:15s}: {e['note']}")
            continue
        line = (f"  {key:15s}: v_bl = {e['v_bl']:.1f} m/s (stopped at {e['bracket'][0]:.1f}, perforated at "
                f"{e['bracket'][1]:.1f}; {e['runs']} runs)")
        if e["a"] is not None:
            line += f"; Recht-Ipson a = {e['a']:.3f}, p = {e['p']:.2f}"
        L.append(line)
        if "v50" in e:
            L.append(f"  {'':15s}  V50 = {e['v50']:.1f} m/s, 95 % [{e['ci95'][0]:.1f}, {e['ci95'][1]:.1f}], "
                     f"sigma {e['sigma']:.1f} m/s, V10 {e['v10']:.1f}, V90 {e['v90']:.1f}")
        elif e.get("v50_note"):
            L.append(f"  {'':15s}  V50: {e['v50_note']}")
        if e.get("note"):
            L.append(f"  {'':15s}  note: {e['note']}")
    L.append(f"  files in {summary['out']}: runs.csv, ballistic_limit.json, ballistic_limit.png, test_report.txt")
    return "\n".join(L)


def _arg(fn):
    """An argparse type that keeps the parser's own message."""
    def parse(text):
        try:
            return fn(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    parse.__name__ = fn.__name__
    return parse


def parser():
    p = argparse.ArgumentParser(
        prog="taichi-dem sweep ballistic-limit",
        description="Ballistic limit of the Table 1 plate per modelling option: bracketed and bisected in "
                    "ensemble batches, Recht-Ipson fit; with --scatter also V50 from randomised runs. "
                    "Rerun with the same --out to resume an interrupted sweep.")
    p.add_argument("--options", default="joint/hertz", type=_arg(parse_options),
                   help="fracture_mode/contact_law pairs, comma-separated (default joint/hertz; all: "
                        + ",".join(OPTIONS) + "); a third part names readings of the paper joined with '+': "
                        "sphere (element masses), vanish (failed elements leave the contact; element/...), "
                        "plastic-twist (twisting joints under the moment law), e.g. element/hertz/vanish+sphere")
    p.add_argument("--grid", type=int, default=21, help="nodes per plate side (default 21, Table 1)")
    p.add_argument("--runs", type=int, default=None, help="randomised runs per option with --scatter (default 40)")
    p.add_argument("--scatter", type=_arg(parse_scatter), default=None,
                   help="randomised inputs, e.g. offset=cell,yield=0.05,fracture=0.1 (impact point within a cell "
                        "of the centre; coefficients of variation of yield stress and fracture strain)")
    p.add_argument("--seed", type=int, default=0, help="seed of the randomised runs (default 0)")
    p.add_argument("--executor", choices=sweep.EXECUTORS, default="local",
                   help="where the batches run: local (default: one after another in this process) or dask "
                        "(one task per batch on a Dask cluster, pip install \"taichi-dem[cluster]\"; with "
                        "--scheduler ADDRESS, else a LocalCluster with one worker per core)")
    p.add_argument("--scheduler", default=None,
                   help="Dask scheduler address (tcp://host:8786); without it --executor dask starts a LocalCluster")
    p.add_argument("--out", default=DEFAULT_OUT, help=f"output folder (default {DEFAULT_OUT})")
    p.add_argument("--speeds", type=float, nargs=2, default=(50.0, 800.0), metavar=("LO", "HI"),
                   help="speed range of the search [m/s] (default 50 800)")
    p.add_argument("--tol", type=float, default=2.0, help="half-width of the final bracket [m/s] (default 2)")
    p.add_argument("--per-round", type=int, default=None, help="speeds per ensemble round (default 5)")
    p.add_argument("--t-end", type=float, default=800e-6,
                   help="simulated time per run [s] (default 8e-4); a run still undecided there continues "
                        "up to --max-t-end")
    p.add_argument("--max-t-end", type=float, default=None,
                   help="longest simulated time of a run still undecided at --t-end [s] (default 10 x --t-end)")
    p.add_argument("--checkpoint-dir", default=None,
                   help="folder for the batches' checkpoints: a batch whose worker died, or a study killed and "
                        "run again, resumes from its last window (on Dask a folder the workers share)")
    p.add_argument("--arch", default="cpu", help="Taichi backend (default cpu)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def main(argv=None) -> dict:
    p = parser()
    args = p.parse_args(argv)
    if args.scheduler is not None and args.executor != "dask":
        p.error("--scheduler needs --executor dask")
    if args.runs is not None and args.scatter is None:
        p.error("--runs needs --scatter (identical inputs give identical runs)")
    if args.max_t_end is not None and not (math.isfinite(args.max_t_end) and args.max_t_end >= args.t_end):
        p.error(f"--max-t-end must be a finite time >= --t-end = {args.t_end!r} s, got {args.max_t_end!r}")
    init(args.arch)
    summary = study(args.out, args.options, grid=args.grid, runs=args.runs, scatter=args.scatter, seed=args.seed,
                    executor=args.executor, scheduler=args.scheduler, speeds=tuple(args.speeds), tol=args.tol,
                    per_round=args.per_round, t_end=args.t_end, progress=False if args.no_progress else None,
                    max_t_end=args.max_t_end, checkpoint_dir=args.checkpoint_dir)
    print(report(summary))
    return summary
