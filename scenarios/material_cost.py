"""What a material law costs per step: the same impact with the paper's law and with the laws a
real test needs (hardening, strain rate, von Mises points, fracture on plastic strain).

The scene: a clamped steel plate 100 x 100 mm, 0.71 mm thick, struck at its centre by a 12.7 mm
steel ball of 8.3 g at 200 m/s, kinematics="von_karman" with the default layered sections, the
automatic time step. Six laws of the same plate (E = 200 GPa, rho = 7900 kg/m^3, sigma_0 = 310 MPa):

  perfect            nu = 0, elastic-perfectly plastic (the paper's law, in fibres)
  hardening          + power hardening sigma_0 + B a^n, B = 1000 MPa, n = 0.65
  hardening_rate     + Cowper-Symonds D = 100 /s, q = 10
  von_mises          nu = 0.3 (von Mises section points), perfectly plastic
  von_mises_hard     nu = 0.3 + power hardening
  von_mises_all      nu = 0.3 + hardening + rate + fracture on the fibres' plastic strain (0.3)

Each law is timed over the first ``--window`` of the impact (default 30 us) after a first launch
of 3 steps (the compile and the first upload), in a fresh process per law, and the rate is
M node-updates per second (points x steps / wall time); each figure is the best of ``--rounds``
rounds. The ratio column is the law's cost over the perfectly plastic step of the same round.

    python scenarios/material_cost.py                    # 31 x 31 and 81 x 81 (about 10 min)
    python scenarios/material_cost.py --grids 31 --quick # 31 x 31, 10 us, one round
    python scenarios/material_cost.py --before ../old    # another checkout's code timed in turns

``--before DIR`` times that checkout's taichi_dem (with this script) beside this one's: for each
law and grid a fresh process of each in turn, so that the machine's drift falls on both alike.
Writes ``material_cost.json`` to ``--out`` (default ``outputs/material_cost/``); ``--reference``
copies it to outputs/reference/ (the speed page's table).
"""
import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, os.environ.get("MATERIAL_COST_CODE", str(ROOT)))

SPEED = 200.0        # the ball's speed [m/s]
STEEL = dict(young=200e9, density=7900.0, yield_stress=310e6)
REPEATS = 3         # fresh runs per process on small grids (the best is kept)
LAWS = ("perfect", "hardening", "hardening_rate", "von_mises", "von_mises_hard", "von_mises_all")


def material(td, law: str):
    """The Material of one of LAWS."""
    hard = td.PowerHardening(coefficient=1000e6, exponent=0.65)
    rate = td.CowperSymonds(D=100.0, q=10.0)
    extra = {"perfect": {}, "hardening": dict(hardening=hard), "hardening_rate": dict(hardening=hard, rate=rate),
             "von_mises": dict(poisson=0.3), "von_mises_hard": dict(poisson=0.3, hardening=hard),
             "von_mises_all": dict(poisson=0.3, hardening=hard, rate=rate, fracture_plastic_strain=0.3)}[law]
    return td.Material(**STEEL, **extra)


def case(td, law: str, n: int, speed: float = SPEED):
    """The impact of the module's docstring on n x n points."""
    clamped = {e: "clamped" for e in ("x0", "x1", "y0", "y1")}
    plate = td.Plate(size=(0.1, 0.1), shape=(n, n), thickness=0.71e-3, material=material(td, law), edges=clamped)
    r = 0.5 * 12.7e-3
    ball = td.RigidBall(radius=r, mass=8.3e-3, center=(0.05, 0.05, r + 0.5 * plate.dx + 1e-5),
                        velocity=(0.0, 0.0, -speed))
    return td.Case(plate, ball=ball, kinematics="von_karman")


def rate(law: str, n: int, window: float) -> dict:
    """Time one law on n x n points in this process: M node-updates/s over the window, the best of
    REPEATS fresh runs (one on grids of more than 2000 points)."""
    import taichi_dem as td

    td.init(arch="cpu")
    best = None
    for _ in range(REPEATS if n * n <= 2000 else 1):
        ens = td.Ensemble([case(td, law, n)])
        dt = float(ens.dt[0])
        t0 = time.perf_counter()
        ens.run(3 * dt, samples=1)
        first = time.perf_counter() - t0
        steps = max(int(round(window / dt)), 1)
        t0 = time.perf_counter()
        res = ens.run(3 * dt + steps * dt, samples=2)[0]
        wall = time.perf_counter() - t0
        ens.close()
        got = {"rate_Mnups": steps * n * n / wall / 1e6, "wall_s": wall, "steps": steps, "dt_s": dt,
               "first_launch_s": first, "plastic_work_J": float(res.series["plastic_work"][-1]),
               "energy_error": float(abs(res.series["energy_error"]).max())}
        if best is None or got["wall_s"] < best["wall_s"]:
            best = got
    return best


def _one(a) -> None:
    out = rate(a.one[0], int(a.one[1]), a.window)
    Path(a.json).write_text(json.dumps(out))


def _timed(root: Path, law: str, n: int, window: float, tmp: str) -> dict:
    out = Path(tmp) / f"{law}-{n}.json"
    env = dict(os.environ, MATERIAL_COST_CODE=str(root), PYTHONPATH=str(root))
    subprocess.run([sys.executable, str(Path(__file__).resolve()), "--one", law, str(n), "--window", str(window),
                    "--json", str(out)], env=env, check=True, cwd=root, stdout=subprocess.DEVNULL)
    return json.loads(out.read_text())


def measure(grids, laws, rounds: int, window: float, before=None) -> dict:
    """{who: [row per grid]} with who "after" (this checkout) and, with before, "before"."""
    roots = {"after": ROOT} if before is None else {"after": ROOT, "before": Path(before).resolve()}
    rows = {who: [] for who in roots}
    with tempfile.TemporaryDirectory() as tmp:
        for n in grids:
            best = {who: {} for who in roots}
            for k in range(rounds):
                for law in laws:
                    for who, root in roots.items():
                        got = _timed(root, law, n, window, tmp)
                        old = best[who].get(law)
                        if old is None or got["rate_Mnups"] > old["rate_Mnups"]:
                            best[who][law] = got
                        print(f"round {k + 1} {who:6s} {n:3d} x {n:<3d} {law:15s} {got['rate_Mnups']:8.3f} M node-updates/s",
                              flush=True)
            for who in roots:
                row = {"grid": n, "rounds": rounds, "laws": best[who]}
                if "perfect" in best[who]:
                    ref = best[who]["perfect"]["rate_Mnups"]
                    row["cost"] = {law: ref / r["rate_Mnups"] for law, r in best[who].items()}
                rows[who].append(row)
    return rows


#: the speed page's block (docs/speed.md): this code beside the code before it, timed in turns
DATA = {"cost": "material_cost.json", "von_mises": "material_cost_von_mises.json",
        "quiet_before": "material_cost_quiet_before.json",
        # the page's readings in words of the three (tests/test_page_numbers.py: none typed in its prose)
        "noise": "material_cost.json", "same_speed": ("material_cost_von_mises.json", "material_cost.json"),
        "quiet": ("material_cost_quiet_before.json", "material_cost.json")}
TITLES = {"perfect": "nu = 0, perfectly plastic", "hardening": "+ power hardening", "hardening_rate": "+ Cowper-Symonds",
          "von_mises": "nu = 0.3 (von Mises points)", "von_mises_hard": "nu = 0.3 + hardening",
          "von_mises_all": "nu = 0.3 + hardening + rate + plastic-strain fracture"}


def _rate(x: float) -> str:
    """A rate [M node-updates/s] to 3 significant digits."""
    return f"{x:.3g}"


def _speedups(res) -> dict:
    """{law: [this code's rate over the code before's, per grid]} of a run timed beside the code before."""
    before = {r["grid"]: r for r in res["before"]}
    out = {}
    for row in res["rows"]:
        for law, got in row["laws"].items():
            out.setdefault(law, []).append(got["rate_Mnups"] / before[row["grid"]]["laws"][law]["rate_Mnups"])
    return out


def _span(values, digits=1, unit="x") -> str:
    lo, hi = f"{min(values):.{digits}f}", f"{max(values):.{digits}f}"
    return f"{lo}{unit}" if lo == hi else f"{lo}-{hi}{unit}"


def _costs(res, law) -> list:
    return [row["cost"][law] for row in res["rows"]]


def findings(res, which) -> list:
    """The speed page's readings in words of the material-cost runs (``which``: "noise", the busy
    run; "same_speed", the von Mises rerun beside the busy run; "quiet", the code before on a
    quieter machine beside the busy run); raises where the data no longer bear the words out."""
    if which == "noise":
        up = _speedups(res)
        noise = up["perfect"]
        vm = up["von_mises"]
        if not all(1 / max(noise) <= v <= max(noise) for v in vm):
            raise ValueError(f"von Mises points {vm} are outside the noise {noise}: 'unchanged within the noise' fails")
        if not all(v > max(noise) for law in ("hardening", "hardening_rate", "von_mises_all") for v in up[law]):
            raise ValueError("a law's speed-up is within the noise of the perfectly plastic step")
        slow = min(vm)
        grid = [row["grid"] for row in res["rows"]][vm.index(slow)]
        return [f"One round, the machine busy with a full test run beside it: read the columns against each other "
                "(the same law, this code against the code before, timed one after the other), not as absolute "
                "rates; the perfectly plastic step is the same code in both, so the difference of its two columns "
                f"({_span(noise)} here) is the machine's noise in this run. Law by law, this code steps power "
                f"hardening {_span(up['hardening'])} faster than the code before, with the rate law "
                f"{_span(up['hardening_rate'])}, von Mises points with hardening {_span(up['von_mises_hard'])} and the "
                f"last row {_span(up['von_mises_all'])}; von Mises points without hardening are unchanged within the "
                f"noise ({' and '.join(f'{v:.2f}x' for v in vm)}): the {slow:.2f}x was timed again alone, in turns, "
                f"two rounds (`--grids {grid} --laws perfect von_mises --rounds 2`, kept as "
                "`material_cost_von_mises.json`):"]
    if which == "same_speed":
        alone, busy = res
        row, before = alone["rows"][0], alone["before"][0]
        a, b = row["laws"]["von_mises"]["rate_Mnups"], before["laws"]["von_mises"]["rate_Mnups"]
        pp = row["laws"]["perfect"]["rate_Mnups"] / before["laws"]["perfect"]["rate_Mnups"]
        if abs(a / b - 1) > 0.05:
            raise ValueError(f"von Mises points {a:.3g} against {b:.3g}: not 'the same speed'")
        if not (pp < 1 < min(_speedups(busy)["perfect"])):
            raise ValueError("the perfectly plastic step no longer reads the other way from the busy run")
        return [f"von Mises points: {_rate(a)} against {_rate(b)}, the same speed (and the perfectly plastic step, "
                f"the same code in both, read {pp:.2f}x in this run, the other way from the table above: the noise of "
                "this machine either side)."]
    if which == "quiet":
        quiet, busy = res
        grid = quiet["rows"][0]["grid"]
        laws = [law for law in quiet["rows"][0]["laws"] if law != "perfect"]
        busy_before = next(r for r in busy["before"] if r["grid"] == grid)["cost"]
        if not all(quiet["rows"][0]["cost"][law] > busy_before[law] for law in laws):
            raise ValueError("a law costs less on the quiet machine: 'a busy machine compresses the cost column' fails")
        fmt = lambda x: f"{x:.1f}x" if x < 20 else f"{x:.0f}x"
        listed = [fmt(busy_before[law]) for law in laws]
        c = lambda law: _span(_costs(busy, law), digits=0)
        return [f"against {', '.join(listed[:-1])} and {listed[-1]} for the same code in the busy run above, so this "
                "code's costs on a quiet machine are likely higher than the busy run's figures. The cost over the "
                f"perfectly plastic step in the busy run is still {c('hardening')} for hardening, "
                f"{c('hardening_rate')} with the rate law, {c('von_mises')} for von Mises points and "
                f"{c('von_mises_all')} for the last row: a flowing fibre's Newton iterations remain the price of "
                "these laws."]
    raise ValueError(f"which = {which!r}: expected one of {sorted(DATA)}")


def table(res, which="cost") -> list:
    """The speed page's table: per grid and law, the rate and the cost over the perfectly plastic
    step of this code and (where timed) of the code before it; for the page's readings in words
    (``which`` "noise", "same_speed", "quiet"), :func:`findings`."""
    if which in ("noise", "same_speed", "quiet"):
        return findings(res, which)
    before = {r["grid"]: r for r in (res.get("before") or [])}
    head = "| grid | material law | rate | cost |" + (" rate before | cost before |" if before else "")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for row in res["rows"]:
        b = before.get(row["grid"])
        for law, got in row["laws"].items():
            cells = [f"{row['grid']} x {row['grid']}", TITLES.get(law, law), _rate(got["rate_Mnups"]),
                     f"{row['cost'][law]:.2f}x"]
            if b is not None and law in b["laws"]:
                cells += [_rate(b["laws"][law]["rate_Mnups"]), f"{b['cost'][law]:.2f}x"]
            lines.append("| " + " | ".join(cells) + " |")
    return lines


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--grids", type=int, nargs="+", default=[31, 81])
    ap.add_argument("--laws", nargs="+", default=list(LAWS), choices=LAWS)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--window", type=float, default=30e-6, help="simulated time timed [s]")
    ap.add_argument("--quick", action="store_true", help="10 us, one round")
    ap.add_argument("--before", default=None, help="another checkout, timed in turns with this one")
    ap.add_argument("--label", default="", help="what this checkout is (written to the JSON)")
    ap.add_argument("--out", default=str(ROOT / "outputs" / "material_cost"))
    ap.add_argument("--reference", action="store_true", help="copy the JSON to outputs/reference/")
    ap.add_argument("--one", nargs=2, metavar=("LAW", "N"), help=argparse.SUPPRESS)
    ap.add_argument("--json", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.one:
        return _one(a)
    if a.quick:
        a.window, a.rounds = 10e-6, 1
    for n in a.grids:
        if n < 5:
            ap.error(f"--grids: {n} points a side; allowed: 5 or more")
    if a.rounds < 1:
        ap.error(f"--rounds {a.rounds}; allowed: 1 or more")
    if not a.window > 0:
        ap.error(f"--window {a.window}; allowed: > 0 s")
    rows = measure(a.grids, a.laws, a.rounds, a.window, a.before)
    from taichi_dem.io.export import provenance

    data = {"label": a.label, "provenance": provenance(ROOT), "before_code": a.before and str(a.before), "scene": f"clamped steel plate 100 x 100 x 0.71 mm, 12.7 mm ball of 8.3 g at {SPEED} m/s, "
                                       f"von Karman layered sections, first {a.window * 1e6:.0f} us",
            "machine": {"cpus": os.cpu_count(), "processor": platform.processor(), "python": platform.python_version()},
            "rows": rows["after"], "before": rows.get("before")}
    out = Path(a.out) / "material_cost.json"
    os.makedirs(out.parent, exist_ok=True)
    tmp = out.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(data, indent=1))
    os.replace(tmp, out)
    print(f"wrote {out}")
    if a.reference:
        shutil.copy(out, ROOT / "outputs" / "reference" / out.name)


if __name__ == "__main__":
    main()
