"""Case: everything one scene is made of, checked at construction (plain Python/NumPy; no Taichi).

A :class:`Case` holds what a :class:`~taichi_dem.Simulation` takes, under the same names. Many
cases run together in an :class:`~taichi_dem.Ensemble`; a Simulation is the one-case view of the
same machinery. Every input error is raised here, before any Taichi work starts.
"""
from __future__ import annotations

import inspect
from typing import Optional, Sequence

import numpy as np

from .._checks import require_real
from .ball import RigidBall
from .loads import PointLoad, PressureLoad
from .plate import Plate

FRACTURE_MODES = ("joint", "element")
ELEMENT_MASSES = ("tributary", "sphere")
FAILED_ELEMENTS = ("meet_ball", "vanish")
TWISTING = ("elastic", "plastic")
KINEMATICS = ("small", "von_karman")
SECTIONS = ("layered", "stress_resultant", "resultant")


def default_element_radius(plate: Plate) -> float:
    """Radius r [m] of the plate's element spheres when the ball does not set it: half the spacing
    (the smaller one of a plate; a beam's dx)."""
    return 0.5 * (plate.dx if plate.is_beam else min(plate.dx, plate.dy))


def _choice(name, value, allowed):
    if not isinstance(value, str) or value not in allowed:
        raise ValueError(f"{name} = {value!r}; allowed: {list(allowed)}")
    return value


class Case:
    """One scene: a plate, its loads, an optional ball, the time step and the initial state.

    plate:    a :class:`Plate`.
    loads:    sequence of :class:`PointLoad` (applied at the nearest node), or one PointLoad.
    ball:     a :class:`RigidBall` or None.
    dt:       time step [s]; None picks ``safety * critical_dt``. A dt above the critical step is
              refused (when the case is set up) unless ``allow_unstable=True``.
    safety:   0 < safety <= 1, the fraction of the critical step used when dt is None.
    fracture_mode: "joint" (a joint breaks on its own, eq. 14) or "element" (the first joint of a
              node to reach theta_d fails the whole element). Used only with a fracture strain.
    initial_deflection, initial_velocity: (nx, ny) arrays [m], [m/s] or callables f(x, y) on the
              grid; zero on supported edges.
    kinematics: "small" (default: the paper's model, w only, linear kinematics) or "von_karman"
              (each point also carries the in-plane displacements u, v; axial and in-plane shear
              joints with von Karman membrane strains; see the model's "large deflections"). With a
              yield stress or a fracture strain the links between the points carry layered
              elastic-plastic sections (membrane force and moment together, taichi_dem.sim.forces.section)
              and break on the surface strain |eps_m| + h/2 |kappa| = eps_d; a ball meets the
              element spheres at (x + u, y + v, w). A plate (ny > 1) needs Poisson's ratio 0.
    section:  how the links of a von Karman plate with a yield stress or a fracture strain carry
              bending and stretching: "layered" (default: the layered sections above, in which the
              membrane force and the moment share each fibre's yield), "stress_resultant" (the same
              section points, each on one yield surface in (N, M): (N/N_p)^2 + |M|/(g M_p) = 1, the
              exact fully plastic interaction of a rectangle at g = 1, with g rising from 2/3 so that
              pure bending follows the paper's backbone; hardening, rate law and every fracture rule
              of the layered sections; no fibres, so cheaper; taichi_dem.sim.forces.stress_resultant)
              or "resultant" (cheaper, about
              the paper's model's cost: the paper's moment-angle joints for bending, their law and
              eq. 14's angle, beside axial links that are elastic-perfectly plastic in the membrane
              force, |N| <= sigma_0 h b, with no interaction between the two; a joint breaks on the
              same surface strain |eps_m| + h/2 |kappa| = eps_d as a layered section point, and a
              link carries half its force once the joint at one of its ends has broken, none once
              both have). Perfect plasticity, Poisson's ratio 0, the strain rule, joint fracture only.
    initial_u, initial_v: in-plane displacements [m] at t = 0 (von_karman only; same forms as
              initial_deflection; zero on edges held in-plane; a beam has no v).

    Readings of the paper it leaves open (the defaults are the model as it was before they existed):

    element_mass: "tributary" (default: node mass rho h a_i b_j, its tributary area) or "sphere"
              (every node carries the mass of its element sphere, rho 4/3 pi r_e^3, r_e =
              :attr:`element_radius`; without a ball that is :func:`default_element_radius`).
    failed_elements: "meet_ball" (default: a failed element keeps its contact sphere) or "vanish"
              (a failed element no longer meets the ball; its mass point keeps moving freely). Only
              with fracture_mode="element", a material with a fracture strain and a ball.
    twisting: "elastic" (default: the twisting joints stay elastic until a crack releases them) or
              "plastic" (they follow the bending joints' moment law, capped by the same moment per
              unit width, m_xy <= 1.5 sigma_0 h^2/6). Plates only, material with a yield stress.

    The attributes carry the names above; ``load_nodes``, ``w0`` and ``v0`` are derived.
    """

    def __init__(self, plate: Plate, loads: Sequence[PointLoad] = (), ball: Optional[RigidBall] = None,
                 dt: Optional[float] = None, *, safety: float = 0.9, allow_unstable: bool = False,
                 fracture_mode: str = "joint", initial_deflection=None, initial_velocity=None,
                 kinematics: str = "small", initial_u=None, initial_v=None, element_mass: str = "tributary",
                 failed_elements: str = "meet_ball", twisting: str = "elastic", section: str = "layered"):
        if not isinstance(plate, Plate):
            raise TypeError(f"plate must be a taichi_dem.Plate, got {plate!r}")
        if isinstance(loads, (PointLoad, PressureLoad)):
            loads = [loads]
        try:
            loads = list(loads)
        except TypeError:
            raise TypeError(f"loads must be a list of taichi_dem.PointLoad (and at most one PressureLoad), "
                            f"got {loads!r}") from None
        pressure = None
        for k, ld in enumerate(loads):
            if isinstance(ld, PressureLoad):
                if pressure is not None:
                    raise ValueError(f"loads[{k}] = {ld!r} is a second PressureLoad (loads[{loads.index(pressure)}] = "
                                     f"{pressure!r} is the first); a case takes at most one (add the pressures "
                                     f"into one)")
                pressure = ld
            elif not isinstance(ld, PointLoad):
                raise TypeError(f"loads[{k}] must be a taichi_dem.PointLoad or PressureLoad, got {ld!r}")
        loads = [ld for ld in loads if isinstance(ld, PointLoad)]
        if not isinstance(kinematics, str) or kinematics not in KINEMATICS:
            raise ValueError(f"kinematics = {kinematics!r}; allowed: {list(KINEMATICS)}")
        vm = not plate.is_beam and plate.material.von_mises   # von Mises section points (both kinematics)
        if vm and plate.material.breakable and fracture_mode != "joint":
            raise ValueError(f"fracture_mode={fracture_mode!r} with von Mises section points (Poisson's ratio "
                             f"{plate.material.poisson!r}, yield_criterion={plate.material.yield_criterion!r}): "
                             f"element failure is built for the paper's joints and the uniaxial sections only; use "
                             f"fracture_mode='joint'")
        if vm and plate.material.softening:
            raise ValueError(f"Material with both fracture_strain ({plate.material.fracture_strain!r}) and "
                             f"fracture_toughness ({plate.material.fracture_toughness!r}) (a softening hinge) and von "
                             f"Mises section points (Poisson's ratio {plate.material.poisson!r}): the softening hinge "
                             f"is built for small mode's nu = 0 joints only; give fracture_strain or fracture_toughness")
        if vm and twisting == "plastic":
            raise ValueError(f"twisting='plastic' with von Mises section points (Poisson's ratio "
                             f"{plate.material.poisson!r}): their fibres carry the twisting moment themselves "
                             f"(plane stress with shear); use twisting='elastic' (the default)")
        if kinematics == "von_karman":
            mat = plate.material
            if not plate.is_beam and mat.poisson != 0.0 and mat.breakable and not mat.plastic:
                raise ValueError(f"kinematics='von_karman' on a plate with Poisson's ratio {mat.poisson!r} and "
                                 f"fracture but no yield_stress: with nu != 0 the section points that break are "
                                 f"the von Mises ones, built for plastic materials; give a yield_stress, or "
                                 f"poisson=0 for an elastic plate that breaks")
            if mat.softening:
                raise ValueError(f"kinematics='von_karman' with both fracture_strain ({mat.fracture_strain!r}) and "
                                 f"fracture_toughness ({mat.fracture_toughness!r}): the softening hinge is built for "
                                 f"small mode's joints only; the section points of von Karman mode take one rule: "
                                 f"give fracture_strain or fracture_toughness")
        else:
            mat = plate.material
            # (a plate with von Mises points has layered sections in small mode too: curvatures only)
            if mat.fracture_plastic_strain is not None and not vm:
                raise ValueError(f"kinematics={kinematics!r} with Material.fracture_plastic_strain="
                                 f"{mat.fracture_plastic_strain!r}: the rule acts on the fibres of the layered "
                                 f"sections, which kinematics='von_karman' uses (and, in small mode, a plate with "
                                 f"von Mises points: yield_criterion='von_mises'); the paper's joints break on "
                                 f"fracture_strain or fracture_toughness")
            if (mat.hardening is not None or mat.rate is not None) and not vm:
                raise ValueError(f"kinematics={kinematics!r} with Material.hardening={mat.hardening!r}, "
                                 f"rate={mat.rate!r}: hardening and strain-rate dependence act on the fibres of "
                                 f"the layered sections, which kinematics='von_karman' uses (and, in small mode, a "
                                 f"plate with von Mises points: yield_criterion='von_mises'); the paper's "
                                 f"moment-angle law (eqs. 8-12) is elastic-perfectly plastic")
        self._check_section(section, plate, kinematics, fracture_mode)
        self._check_fracture_length(plate, kinematics, section, fracture_mode)
        if kinematics != "von_karman" and (initial_u is not None or initial_v is not None):
            given = " and ".join(n for n, a in (("initial_u", initial_u), ("initial_v", initial_v)) if a is not None)
            raise ValueError(f"initial_u / initial_v (in-plane displacements) need kinematics='von_karman'; got "
                             f"{given} with kinematics={kinematics!r}")
        if plate.is_beam and initial_v is not None:
            raise ValueError(f"initial_v: a beam (ny == 1) has no in-plane displacement v; got an array of shape "
                             f"{np.shape(initial_v)}, allowed for a beam: initial_v=None")
        self.kinematics = kinematics
        self.pressure = pressure
        if ball is not None and not isinstance(ball, RigidBall):
            raise TypeError(f"ball must be a taichi_dem.RigidBall or None, got {ball!r}")
        self.safety = require_real("safety", safety, low=0.0, high=1.0, low_open=True)
        if fracture_mode not in FRACTURE_MODES:
            raise ValueError(f"fracture_mode = {fracture_mode!r}; allowed: {list(FRACTURE_MODES)}")
        self._check_readings(plate, ball, fracture_mode, element_mass, failed_elements, twisting, kinematics)
        if dt is not None:
            dt = require_real("dt", dt, positive=True)
        if not isinstance(allow_unstable, (bool, np.bool_)):
            raise TypeError(f"allow_unstable must be True or False, got {allow_unstable!r}")
        self.plate = plate
        self.loads = tuple(loads)
        self.ball = ball
        self.dt = dt
        self.allow_unstable = bool(allow_unstable)
        self.fracture_mode = fracture_mode
        self.element_mass = element_mass
        self.failed_elements = failed_elements
        self.twisting = twisting
        self.section = section
        self.initial_deflection = initial_deflection
        self.initial_velocity = initial_velocity
        fixed = plate.fixed_mask()
        self.fixed = fixed
        nodes = []
        for k, ld in enumerate(self.loads):
            i, j = plate.nearest_node(ld.at, what=f"loads[{k}].at")
            if fixed[i, j]:
                raise ValueError(f"loads[{k}].at = {ld.at!r} falls on node ({i}, {j}) of a supported edge, "
                                 f"where w = 0 and a load does nothing; move it inside the plate")
            nodes.append((i, j))
        self.load_nodes = tuple(nodes)
        self.w0 = self._grid_input("initial_deflection", initial_deflection)
        self.v0 = self._grid_input("initial_velocity", initial_velocity)
        self.initial_u, self.initial_v = initial_u, initial_v
        if kinematics == "von_karman":
            u_fixed, v_fixed = plate.inplane_fixed()
            self.u0 = self._grid_input("initial_u", initial_u, u_fixed)
            self.uv0 = self._grid_input("initial_v", initial_v, v_fixed)
        if ball is not None:
            self._check_ball_start()

    def replace(self, **changes) -> "Case":
        """A new Case: this one's inputs with ``changes`` (any of the constructor's keywords, e.g.
        ``case.replace(dt=5e-8, kinematics="von_karman")``), checked again like a new Case."""
        names = list(inspect.signature(Case.__init__).parameters)[1:]
        unknown = sorted(set(changes) - set(names))
        if unknown:
            raise TypeError(f"Case.replace: unknown keyword(s) {unknown}; allowed: {names}")
        args = {n: getattr(self, n) for n in names if n != "loads"}
        args["loads"] = list(self.loads) + ([self.pressure] if self.pressure is not None else [])
        args.update(changes)
        return Case(**args)

    @staticmethod
    def _check_section(section, plate, kinematics, fracture_mode):
        """section="resultant" or "stress_resultant" and what each needs, refused before any work."""
        _choice("section", section, SECTIONS)
        if section == "layered":
            return
        mat = plate.material
        why = []
        if kinematics != "von_karman":
            why.append(f"kinematics='von_karman' (got {kinematics!r}; small mode has the paper's joints"
                       + (" already)" if section == "resultant" else ", no sections)"))
        if not (mat.plastic or mat.breakable):
            why.append(f"a material with a yield_stress or a fracture strain (got yield_stress={mat.yield_stress!r}, "
                       f"fracture_strain={mat.fracture_strain!r}: an elastic plate has no sections)")
        if not plate.is_beam and mat.poisson != 0.0:
            why.append(f"Poisson's ratio 0 on a plate (got {mat.poisson!r}: von Mises points, layered only)")
        if section == "resultant":   # (the resultant links: the paper's joints, perfect plasticity)
            if mat.hardening is not None or mat.rate is not None or mat.fracture_plastic_strain is not None:
                why.append(f"perfect plasticity (hardening, rate and fracture_plastic_strain act on the layered "
                           f"sections' fibres; got hardening={mat.hardening!r}, rate={mat.rate!r}, "
                           f"fracture_plastic_strain={mat.fracture_plastic_strain!r})")
            if mat.fracture_toughness is not None:
                why.append(f"the paper's strain rule (got fracture_toughness={mat.fracture_toughness!r}: the crack "
                           f"band is built for the layered sections and small mode)")
            if mat.breakable and fracture_mode != "joint":
                why.append(f"fracture_mode='joint' (got {fracture_mode!r})")
        if why:
            raise ValueError(f"section = {section!r} needs {'; and '.join(why)}; allowed otherwise: "
                             f"section='layered'")

    @staticmethod
    def _check_fracture_length(plate, kinematics, section, fracture_mode):
        """Material.fracture_length acts on the paper's joints, one at a time; refused elsewhere."""
        mat = plate.material
        if mat.fracture_length is None:
            return
        why = []
        vm = not plate.is_beam and mat.von_mises
        if vm or (kinematics == "von_karman" and section != "resultant"):
            why.append(f"the paper's moment-angle joints (small mode, or kinematics='von_karman' with "
                       f"section='resultant'; got kinematics={kinematics!r}, section={section!r}"
                       + (f", von Mises points for Poisson's ratio {mat.poisson!r}" if vm else "") + ")")
        if fracture_mode != "joint":
            why.append(f"fracture_mode='joint' (got {fracture_mode!r})")
        if why:
            raise ValueError(f"Material.fracture_length={mat.fracture_length!r} needs {'; and '.join(why)}")

    @staticmethod
    def _check_readings(plate, ball, fracture_mode, element_mass, failed_elements, twisting, kinematics="small"):
        """The readings of the paper (element_mass, failed_elements, twisting) and the combinations
        they need, refused before any work."""
        _choice("element_mass", element_mass, ELEMENT_MASSES)
        _choice("failed_elements", failed_elements, FAILED_ELEMENTS)
        _choice("twisting", twisting, TWISTING)
        if element_mass == "sphere" and kinematics != "small":
            # the in-plane critical step (stability.inplane_lambda_max) is estimated with the
            # tributary masses; the sphere masses are a reading of the paper's (small) model
            raise ValueError(f"element_mass = 'sphere' needs kinematics='small' (got {kinematics!r}); "
                             f"allowed with von Karman kinematics: element_mass='tributary'")
        mat = plate.material
        if failed_elements == "vanish":
            missing = []
            if fracture_mode != "element":
                missing.append(f"fracture_mode='element' (got {fracture_mode!r})")
            if not mat.breakable:
                missing.append("a material with a fracture_strain or fracture_toughness")
            if ball is None:
                missing.append("a ball")
            if missing:
                raise ValueError(f"failed_elements = 'vanish' (a failed element no longer meets the ball) needs "
                                 f"{' and '.join(missing)}; allowed otherwise: failed_elements='meet_ball'")
        if twisting == "plastic":
            if plate.is_beam:
                raise ValueError("twisting = 'plastic' needs a plate: a beam (shape (n, 1)) has no twisting "
                                 "joints; allowed for a beam: twisting='elastic'")
            if not mat.plastic:
                raise ValueError("twisting = 'plastic' needs a material with a yield_stress (the moment law "
                                 "caps the twisting moment at 1.5 sigma_0 h^2/6); allowed for an elastic "
                                 "material: twisting='elastic'")

    @property
    def element_radius(self) -> float:
        """Radius of the plate's element spheres [m], that is the ball's ``element_radius`` if it sets one,
        else :func:`default_element_radius` (half the spacing). The contact uses it, and the
        sphere masses (element_mass="sphere") too, with or without a ball."""
        r = self.ball.element_radius if self.ball is not None else None
        return float(r) if r is not None else default_element_radius(self.plate)

    @property
    def sphere_mass(self) -> float:
        """Mass of one element sphere, rho 4/3 pi r_e^3 [kg] (the node mass with element_mass="sphere")."""
        return float(self.plate.material.density * 4.0 / 3.0 * np.pi * self.element_radius**3)

    def masses(self) -> np.ndarray:
        """The node masses [kg], shape (nx, ny): rho h a_i b_j (element_mass="tributary") or the
        element sphere's rho 4/3 pi r_e^3 at every node ("sphere"). The one place they are defined
        for Python (the kernels read the same choice from the parameter row: structure.parameters)."""
        if self.element_mass == "sphere":
            return np.full(self.plate.shape, self.sphere_mass)
        return self.plate.masses()

    @property
    def plastic_twisting(self) -> bool:
        """True when the twisting joints follow the moment law (twisting="plastic")."""
        return self.twisting == "plastic"

    @property
    def breaks_elements(self) -> bool:
        """True when a failing joint fails its whole element (fracture_mode='element' with fracture)."""
        return self.plate.material.breakable and self.fracture_mode == "element"

    def _grid_input(self, name, value, zero_on=None):
        p = self.plate
        if value is None:
            return np.zeros(p.shape)
        if callable(value):
            X, Y = np.meshgrid(p.x, p.y, indexing="ij")
            arr = np.asarray(value(X, Y), dtype=float)
            arr = np.broadcast_to(arr, p.shape).copy()
        else:
            arr = np.asarray(value, dtype=float)
            if arr.shape != p.shape:
                raise ValueError(f"{name} must have the grid shape {p.shape}, got {arr.shape}")
            arr = arr.copy()
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} must be finite everywhere")
        arr[self.fixed if zero_on is None else zero_on] = 0.0
        return arr

    def _check_ball_start(self):
        p, ball = self.plate, self.ball
        x, y, z = ball.center
        lx, ly = p.size
        if not (0.0 <= x <= lx and (p.is_beam or 0.0 <= y <= ly)):
            raise ValueError(f"ball.center = {ball.center!r} must lie above or below the plate: "
                             f"0 <= x <= {lx} and 0 <= y <= {ly} (metres)")
        r_e = self.element_radius
        X, Y = np.meshgrid(p.x, p.y, indexing="ij")
        d = np.sqrt((X - x) ** 2 + (Y - y) ** 2 + (self.w0 - z) ** 2)
        if np.min(d) < ball.radius + r_e:
            raise ValueError(f"ball.center = {ball.center!r} starts overlapping the plate's element spheres "
                             f"(closest distance {np.min(d):.4g} m < ball radius + element radius "
                             f"{ball.radius + r_e:.4g} m); start it clear of the plate")

    def __repr__(self):
        parts = [f"plate={self.plate!r}"]
        if self.loads:
            parts.append(f"loads={list(self.loads)!r}")
        if self.pressure is not None:
            parts.append(f"pressure={self.pressure!r}")
        if self.kinematics != "small":
            parts.append(f"kinematics={self.kinematics!r}")
        if self.section != "layered":
            parts.append(f"section={self.section!r}")
        if self.ball is not None:
            parts.append(f"ball={self.ball!r}")
        parts.append(f"dt={self.dt!r}")
        if self.plate.material.breakable:
            parts.append(f"fracture_mode={self.fracture_mode!r}")
        for name, default in (("element_mass", "tributary"), ("failed_elements", "meet_ball"),
                              ("twisting", "elastic")):
            if getattr(self, name) != default:
                parts.append(f"{name}={getattr(self, name)!r}")
        return f"Case({', '.join(parts)})"
