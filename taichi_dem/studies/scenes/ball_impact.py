"""Paper section 5.3, Table 1: a rigid ball hits the centre of a simply supported aluminium plate
(elastic-perfectly plastic joints, fracture at 9 % bending surface strain).

What the paper leaves open and we choose (docs/theory/choices.md): plate density 2700 kg/m^3; Hertz
contact between the ball and each element sphere (radius 3 mm), with E* = E of the plate (rigid
ball); joints break one by one (fracture_mode="joint"); twisting joints stay elastic and release
when a crack reaches a corner of their cell. The ball starts 0.1 mm above the plate.
"""
from __future__ import annotations

import numpy as np

from . import _common as C
from ..._checks import require_real
from ...backend import init
from ...model.ball import RigidBall
from ...model.case import Case
from ...model.exact import hertz_stiffness
from ...model.material import Material
from ...model.plate import Plate
from ...run.simulation import Simulation
from ...run.stop import met_plate

NAME = "ball_impact"
DESCRIPTION = "Rigid ball impact on an elastic-plastic plate with fracture (paper Table 1, Fig. 10)"
DEFAULT_OUT = "outputs/ball_impact"

TABLE1 = dict(young=71.6e9, yield_stress=505e6, density=2700.0, fracture_strain=0.09, size=0.12,
              thickness=0.006, shape=(21, 21), ball_radius=0.010, ball_mass=0.0224, speed=200.0, dt=1e-7)
PAPER_TIMES_US = (18.0, 41.0, 160.0, 315.0)
PAPER_EVENTS = {
    18.0: "the centre element has failed",
    41.0: "plastic deformation spreads where the ball touches",
    160.0: "the plastic zone is a cross along the plate's axes",
    315.0: "the ball has gone through the plate, which vibrates freely",
}
SS = {e: "simply_supported" for e in ("x0", "x1", "y0", "y1")}


def table1_case(speed: float = TABLE1["speed"], *, fracture_mode: str = "joint", contact_law: str = "hertz",
                dt=TABLE1["dt"], shape=TABLE1["shape"], plastic: bool = True, breakable: bool = True,
                contact_modulus=None, gap: float = 1e-4, offset_x: float = 0.0, offset_y: float = 0.0,
                yield_stress=None, fracture_strain=None, fracture_toughness=None, hardening=None, rate=None,
                poisson: float = 0.0, fracture_length=None, **case_kwargs):
    """The Table 1 scene as a :class:`~taichi_dem.Case`: the ball above the centre (moved by
    ``offset_x``, ``offset_y`` [m]), moving down at ``speed`` m/s. ``yield_stress`` [Pa] and
    ``fracture_strain`` replace Table 1's values (for scattered inputs); ``fracture_toughness``
    (G_c [J/m^2]) replaces the paper's strain rule by the rule with a length scale, or, with
    ``fracture_strain`` given as well, makes a softening hinge (see :class:`~taichi_dem.Material`);
    ``fracture_length`` (l [m]) averages the strain rule's strain over l (see the Material);
    ``hardening``, ``rate`` and ``poisson`` go to the Material (they need kinematics="von_karman"; with
    poisson != 0 the plate's fibres are von Mises ones); further
    keywords go to
    the Case (safety, allow_unstable, initial_deflection, initial_velocity, element_mass,
    failed_elements, twisting)."""
    speed = require_real("speed (the ball's speed towards the plate, m/s)", speed, positive=True)
    p = TABLE1
    ys = p["yield_stress"] if yield_stress is None else yield_stress
    ef = p["fracture_strain"] if fracture_strain is None else fracture_strain
    if fracture_toughness is not None:   # with fracture_strain given too: a softening hinge
        breaks = dict(fracture_toughness=fracture_toughness if breakable else None,
                      fracture_strain=fracture_strain if breakable else None)
    else:
        breaks = dict(fracture_strain=ef if breakable else None,
                      fracture_length=fracture_length if breakable else None)
    mat = Material(young=p["young"], density=p["density"], yield_stress=ys if plastic else None,
                   hardening=hardening, rate=rate, poisson=poisson, **breaks)
    plate = Plate(size=(p["size"], p["size"]), shape=shape, thickness=p["thickness"], material=mat, edges=SS)
    r_e = 0.5 * plate.dx
    c = 0.5 * p["size"]
    extra = {}
    if contact_law == "linear":
        # secant stiffness of the Hertz law at the indentation that would take all the ball's energy
        k_h = hertz_stiffness(contact_modulus or p["young"], p["ball_radius"] * r_e / (p["ball_radius"] + r_e))
        delta = (2.5 * 0.5 * p["ball_mass"] * speed**2 / k_h) ** 0.4
        extra["contact_stiffness"] = float(k_h * np.sqrt(delta))
    ball = RigidBall(radius=p["ball_radius"], mass=p["ball_mass"],
                     center=(c + offset_x, c + offset_y, p["ball_radius"] + r_e + gap),
                     velocity=(0.0, 0.0, -float(speed)),
                     contact_law=contact_law, contact_modulus=contact_modulus, **extra)
    return Case(plate, ball=ball, dt=dt, fracture_mode=fracture_mode, **case_kwargs)


def table1_simulation(speed: float = TABLE1["speed"], *, fracture_mode: str = "joint", contact_law: str = "hertz",
                      dt=TABLE1["dt"], shape=TABLE1["shape"], plastic: bool = True, breakable: bool = True,
                      contact_modulus=None, gap: float = 1e-4, stepping: str = "auto", **case_kwargs):
    """The Table 1 scene as a Simulation, built from :func:`table1_case` (same keywords)."""
    case = table1_case(speed, fracture_mode=fracture_mode, contact_law=contact_law, dt=dt, shape=shape,
                       plastic=plastic, breakable=breakable, contact_modulus=contact_modulus, gap=gap, **case_kwargs)
    return Simulation.from_case(case, stepping=stepping)


def outcome(res, sim) -> dict:
    """Perforation (ball below the plate, moving away, no contact), stopped (moving back up),
    embedded (still moving down into the plate) or "no contact" (the ball has not reached the
    plate within the run)."""
    z, vz = res.ball_position[:, 2], res.ball_velocity[:, 2]
    r = sim.ball.radius
    force = res.series["contact_force"]
    snap = sim.snapshot()
    w_min = float(snap["w"].min())
    below = z[-1] < -r - sim.plate.thickness
    free = abs(force[-1]) == 0.0
    if not met_plate(res):
        kind = "no contact"     # still on its way: nothing to say about the plate yet
    elif below and vz[-1] < 0 and free:
        kind = "perforation"
    elif vz[-1] >= 0:
        kind = "stopped"        # the plate stopped the ball; it is moving back up (or at rest)
    else:
        kind = "embedded"       # still moving down into the plate
    return {"outcome": kind, "residual_speed": float(-vz[-1]) if kind == "perforation" else 0.0,
            "final_ball_z": float(z[-1]), "final_ball_vz": float(vz[-1]), "lowest_plate_point": w_min}


def _event_times(res) -> dict:
    s = res.series
    t_us = res.t * 1e6

    def first(mask):
        idx = np.flatnonzero(mask)
        return float(t_us[idx[0]]) if idx.size else None

    return {"first_contact_us": first(s["contact_force"] > 0), "first_yield_us": first(s["yielded_joints"] > 0),
            "first_fracture_us": first(s["broken_joints"] > 0)}


def _maps(snapshots, plate, folder, plt):
    times = sorted(snapshots)
    fig, axes = plt.subplots(2, len(times), figsize=(3.2 * len(times), 6.2), squeeze=False)
    x, y = plate.x * 1e3, plate.y * 1e3
    for k, t in enumerate(times):
        snap = snapshots[t]
        plastic = np.maximum(np.abs(snap["theta_p_x"]), np.abs(snap["theta_p_y"]))
        ax = axes[0, k]
        from matplotlib.colors import LogNorm

        im = ax.pcolormesh(x, y, np.maximum(plastic, 1e-5).T, shading="nearest", cmap="magma_r",
                           norm=LogNorm(vmin=1e-4, vmax=0.3))
        ax.set_title(f"{t * 1e6:.0f} us: plastic angle", fontsize=9)
        ax.set_aspect("equal")
        fig.colorbar(im, ax=ax, fraction=0.046, label="max |theta_p| [rad]")
        ax = axes[1, k]
        broken = (~snap["intact_x"]).astype(int) + (~snap["intact_y"]).astype(int)
        im = ax.pcolormesh(x, y, broken.T, shading="nearest", cmap="Reds", vmin=0, vmax=2)
        det = np.argwhere(snap["detached"])
        if det.size:
            ax.plot(x[det[:, 0]], y[det[:, 1]], "kx", ms=5, label="detached")
            ax.legend(fontsize=7, loc="upper right")
        ax.set_title(f"{t * 1e6:.0f} us: broken joints per node", fontsize=9)
        ax.set_aspect("equal")
        fig.colorbar(im, ax=ax, fraction=0.046, ticks=[0, 1, 2])
    for ax in axes.ravel():
        ax.set_xlabel("x [mm]", fontsize=8)
        ax.set_ylabel("y [mm]", fontsize=8)
        ax.tick_params(labelsize=7)
    fig.suptitle("Plastic zone and broken joints at the paper's Fig. 10 times", fontsize=11)
    fig.tight_layout()
    return C.save_figure(fig, folder, "plastic_zone_and_fracture.png")


def closure_text(energy_error_max: float) -> str:
    """The ledger's closure as the console and the chart's title both print it ("0.0058 %")."""
    return f"{100.0 * energy_error_max:.2g} %"


# probes around the centre, nearest first: the chart plots the nearest one still attached to the
# plate at the end (the centre element breaks free at 200 m/s and falls away); (cells in x, in y)
NEAR_CENTRE = ((0, 0), (1, 0), (1, 1), (2, 0), (2, 1), (2, 2), (3, 0), (4, 0))


def _probe_name(di: int, dj: int) -> str:
    if (di, dj) == (0, 0):
        return "centre"
    return f"centre+{di}dx" + (f"+{dj}dy" if dj else "")


def probes_near_centre(plate) -> dict:
    """{name: (x, y)} of the nodes NEAR_CENTRE (the cells beyond the grid left out)."""
    ci, cj = (plate.nx - 1) // 2, (plate.ny - 1) // 2
    out = {}
    for di, dj in NEAR_CENTRE:
        if ci + di < plate.nx and cj + dj < plate.ny:
            out[_probe_name(di, dj)] = (float(plate.x[ci + di]), float(plate.y[cj + dj]))
    return out


def plate_probe(res, sim, probes) -> dict:
    """The probe the chart shows as "the plate": the one nearest the centre whose node is still
    attached (not detached) at the end of the run. Returns name, (x, y) [m], and the detached
    probes nearer the centre (left out of the chart: they fly away with the broken-out piece)."""
    snap = sim.snapshot()
    detached = snap.get("detached")
    skipped = []
    for name, pt in probes.items():
        i, j = sim.plate.nearest_node(pt)
        if detached is not None and detached[i, j]:
            skipped.append(name)
            continue
        return {"name": name, "at": pt, "detached_nearer": skipped}
    return {"name": None, "at": None, "detached_nearer": skipped}   # everything near the centre broke free


def _histories(res, sim, probes, energy_error_max, folder, plt):
    from matplotlib.lines import Line2D

    t_us = res.t * 1e6
    # the legends go in their own row under the plots, so that they never cover a curve
    fig = plt.figure(figsize=(12, 5.6))
    grid = fig.add_gridspec(2, 2, height_ratios=[4.0, 1.25], hspace=0.32, wspace=0.42)
    a1, a2 = fig.add_subplot(grid[0, 0]), fig.add_subplot(grid[0, 1])
    k1, k2 = fig.add_subplot(grid[1, 0]), fig.add_subplot(grid[1, 1])
    k1.axis("off")
    k2.axis("off")
    h1 = a1.plot(t_us, res.ball_position[:, 2] * 1e3, "b-", label="ball centre height z [mm]")
    pick = plate_probe(res, sim, probes)
    if pick["name"] is not None:
        x, y = (1e3 * v for v in pick["at"])
        where = "the plate centre" if pick["name"] == "centre" else \
            f"({x:.0f}, {y:.0f}) mm, the attached node nearest the centre"
        h1 += a1.plot(t_us, res.probes[pick["name"]] * 1e3, "g-", label=f"plate deflection w [mm] at {where}")
    a1.axhline(0.0, color="gray", lw=0.6)
    a1.set_xlabel("t [us]")
    a1.set_ylabel("z, w [mm]")
    a1b = a1.twinx()
    h1 += a1b.plot(t_us, res.ball_velocity[:, 2], "r--", label="ball velocity v_z [m/s] (right axis)")
    a1b.set_ylabel("v_z [m/s]", color="r")
    if pick["detached_nearer"]:
        at = ", ".join("({:.0f}, {:.0f})".format(*(1e3 * v for v in probes[n])) for n in pick["detached_nearer"])
        low = min(float(res.probes[n].min()) for n in pick["detached_nearer"]) * 1e3
        h1.append(Line2D([], [], ls="none", label=f"not shown: the detached element(s) at {at} mm, which fly off\n"
                                                  f"(down to {low:.0f} mm; their w columns are in ball_impact.csv)"))
    k1.legend(handles=h1, loc="upper left", fontsize=8, frameon=False)
    a1.set_title("Ball and plate")
    s = res.series
    parts = [("plate_kinetic_energy", "plate kinetic"), ("ball_kinetic_energy", "ball kinetic"),
             ("elastic_energy", "elastic"), ("contact_energy", "contact"), ("plastic_work", "plastic work"),
             ("fracture_energy", "released by fracture")]
    a2.stackplot(t_us, *[s[k] for k, _ in parts], labels=[lab for _, lab in parts], alpha=0.85)
    a2.plot(t_us, s["external_work"] + s["kinetic_energy"][0], "k--", lw=1, label="input (ball's initial energy)")
    a2.set_xlabel("t [us]")
    a2.set_ylabel("energy [J]")
    a2.set_title(f"Energy ledger (balance closes to {closure_text(energy_error_max)})")
    h2, l2 = a2.get_legend_handles_labels()
    k2.legend(h2, l2, loc="upper left", fontsize=8, ncol=3, frameon=False)
    return C.save_figure(fig, folder, "ball_and_energy.png")


def run(out=DEFAULT_OUT, frames: int = 100, arch: str = "cpu", t_end: float = 400e-6, speed: float = 200.0,
        fracture_mode: str = "joint", contact_law: str = "hertz", keep: bool = False, progress=None,
        reference: bool = False) -> dict:
    """Run the scene into ``out``; ``reference=True`` also copies its pictures to outputs/reference/."""
    t_end = require_real("t_end [s]", t_end, positive=True)
    init(arch)
    folder = C.out_dir(out, keep)
    sim = table1_simulation(speed, fracture_mode=fracture_mode, contact_law=contact_law)
    steps = C.steps_for("t_end", t_end, sim.dt)
    probes = probes_near_centre(sim.plate)
    res = sim.run(steps * sim.dt, probes=probes, frames=frames, out_dir=folder if frames else None,
                  progress=progress, samples=max(1, min(800, steps)), overwrite=True,
                  snapshots_at=[t * 1e-6 for t in PAPER_TIMES_US if t * 1e-6 <= t_end])
    res.to_csv(C.output_path(folder, "ball_impact.csv"))
    s = res.series
    err = float(np.max(np.abs(s["energy_error"])))
    plt = C.pyplot()
    pictures = [_histories(res, sim, probes, err, folder, plt)]
    if res.snapshots:
        pictures.append(_maps(res.snapshots, sim.plate, folder, plt))
    if reference:
        C.copy_to_reference(pictures)
    summary = {"scene": NAME, "speed": speed, "fracture_mode": fracture_mode, "contact_law": contact_law,
               "dt": sim.dt, "critical_dt": sim.critical_dt, "steps": res.info["steps"],
               "t_end_asked": t_end, "t_end": float(res.t[-1]),
               "wall_time_s": res.info["wall_time_s"], "energy_error_max": err,
               "final": {k: float(s[k][-1]) for k in ("kinetic_energy", "elastic_energy", "plastic_work",
                                                      "fracture_energy", "contact_energy", "external_work")},
               "initial_energy": float(s["kinetic_energy"][0]),
               **_event_times(res), **outcome(res, sim), "at_paper_times": {}}
    ci, cj = (sim.plate.nx - 1) // 2, (sim.plate.ny - 1) // 2
    for t, snap in sorted(res.snapshots.items()):
        summary["at_paper_times"][round(t * 1e6)] = {
            "yielded_nodes": int(snap["yielded"].sum()),
            "broken_joints": int((~snap["intact_x"]).sum() + (~snap["intact_y"]).sum()),
            "detached_nodes": int(snap["detached"].sum()),
            "centre_failed": bool(not snap["intact_x"][ci, cj] or not snap["intact_y"][ci, cj]),
            "axis_to_diagonal": axis_to_diagonal_ratio(snap),
            "ball_z_mm": float(snap["ball_center"][2] * 1e3),
        }
    sim.close()
    return summary


def axis_to_diagonal_ratio(snap) -> float:
    """How much longer the plastic zone is along the plate's axes than along its diagonals: the mean
    plastic angle max(|theta_p_x|, |theta_p_y|) on the four axis half-lines over the mean on the four
    diagonal half-lines, both at the nodes 0.2 c < r <= 0.8 c from the centre (c: half the grid,
    so outside the fractured centre and clear of the supports). > 1: a cross along the axes."""
    P = np.maximum(np.abs(snap["theta_p_x"]), np.abs(snap["theta_p_y"]))
    c = P.shape[0] // 2
    axis, diag = [], []
    for k in range(1, c + 1):
        if 0.2 * c < k <= 0.8 * c:
            axis += [P[c + k, c], P[c - k, c], P[c, c + k], P[c, c - k]]
        if 0.2 * c < k * np.sqrt(2) <= 0.8 * c:
            diag += [P[c + k, c + k], P[c - k, c - k], P[c + k, c - k], P[c - k, c + k]]
    d = float(np.mean(diag)) if diag else 0.0
    a = float(np.mean(axis)) if axis else 0.0
    return a / d if d > 0 else (np.inf if a > 0 else 0.0)


def _us(t) -> str:
    """An event time [us] for the report, "-" when the event did not happen."""
    return "-" if t is None else f"{t:.1f} us"


def report(s: dict) -> str:
    e = s["final"]
    steps = f"{s['steps']} step" + ("" if s["steps"] == 1 else "s")
    L = [f"{NAME}: Table 1, ball {s['speed']:.0f} m/s, fracture_mode={s['fracture_mode']}, contact={s['contact_law']}",
         f"  dt = {s['dt']:.3g} s (critical {s['critical_dt']:.3g} s), {steps} to t = {1e6 * s['t_end']:.4g} us "
         f"in {s['wall_time_s']:.2f} s",
         f"  events: first contact {_us(s['first_contact_us'])}, first yield {_us(s['first_yield_us'])}, "
         f"first fracture {_us(s['first_fracture_us'])}"]
    if s["outcome"] == "no contact":
        L.append(f"  outcome: no contact (the ball has not reached the plate by t = {1e6 * s['t_end']:.4g} us; "
                 f"ball z = {1e3 * s['final_ball_z']:.1f} mm, v_z = {s['final_ball_vz']:.1f} m/s)")
    else:
        L.append(f"  outcome: {s['outcome']} (ball z = {1e3 * s['final_ball_z']:.1f} mm, v_z = "
                 f"{s['final_ball_vz']:.1f} m/s, residual speed {s['residual_speed']:.1f} m/s)")
    L += [f"  energy ledger at the end [J]: input {s['initial_energy']:.2f} = kinetic {e['kinetic_energy']:.2f} + "
          f"elastic {e['elastic_energy']:.2f} + contact {e['contact_energy']:.2f} + plastic {e['plastic_work']:.2f} "
          f"+ fracture {e['fracture_energy']:.2f};  balance closes to {closure_text(s['energy_error_max'])} "
          f"(max over time)"]
    rows = []
    for t, ev in PAPER_EVENTS.items():
        a = s["at_paper_times"].get(round(t))
        if a is None:
            continue
        if t == 18.0:
            ours = "centre failed: " + ("yes" if a["centre_failed"] else "no")
        elif t == 41.0:
            ours = f"{a['yielded_nodes']} yielded nodes, {a['broken_joints']} broken joints"
        elif t == 160.0:
            r = a["axis_to_diagonal"]
            ours = "cross-shaped plastic zone: " + ("yes" if r > 1 else "no") + \
                   f" (plastic angle {r:.1f}x larger along the axes than the diagonals; {a['yielded_nodes']} yielded nodes)"
        else:
            ours = f"ball at z = {a['ball_z_mm']:.1f} mm; " + ("through the plate" if s["outcome"] == "perforation"
                                                                else f"NOT through: {s['outcome']}")
        rows.append(f"    {t:5.0f} us  paper: {ev:55s} here: {ours}")
    if rows:
        L += ["  against the paper's Fig. 10:", *rows]
    else:
        times = ", ".join(f"{t:.0f}" for t in PAPER_TIMES_US)
        L.append(f"  against the paper's Fig. 10: nothing to compare: its times ({times} us) all lie after this "
                 f"run's end (t = {1e6 * s['t_end']:.4g} us); the default --t-end 400e-6 covers them")
    return "\n".join(L)


def main(argv=None):
    p = C.parser(NAME, DESCRIPTION, DEFAULT_OUT, 100)
    p.add_argument("--speed", type=float, default=200.0, help="ball speed [m/s] (default 200, Table 1)")
    p.add_argument("--t-end", type=float, default=400e-6, help="simulated time [s] (default 400e-6)")
    p.add_argument("--fracture-mode", choices=("joint", "element"), default="joint",
                   help="what breaks: one joint at a time (default) or the whole element")
    p.add_argument("--contact-law", choices=("hertz", "linear"), default="hertz",
                   help="ball-element contact law (default hertz)")
    args = p.parse_args(argv)
    C.require_positive(p, "--speed", args.speed, "m/s (towards the plate)")
    C.require_positive(p, "--t-end", args.t_end, "s")
    summary = run(args.out, args.frames, args.arch, args.t_end, args.speed, args.fracture_mode, args.contact_law,
                  keep=args.keep, progress=False if args.no_progress else None, reference=args.reference)
    print(report(summary))
    return summary
