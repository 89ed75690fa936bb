"""What decides the generated code (Physics) and what only sets numbers in it (parameters).

The modelling options that studies compare side by side (what fails, a joint or its element; the
contact law; the node masses, tributary or element sphere; whether a failed element still meets
the ball) are parameters too, so that one launch steps all of them. Plastic twisting joints are
compiled (they need plastic state per twist cell, allocated only then).

Plain Python/NumPy, no Taichi. A :class:`Physics` is frozen and hashable: it is the key of the
compiled-program cache (taichi_dem.sim.program), so every case of the same physics runs on one
compiled program, whatever its grid, edges or number of cases. A :class:`Structure` adds the grid
and edges: the cases of one structure step together in one group. The per-case parameter table
(grid, edges, time step, stiffnesses, masses, yield moments, fracture angles, contact constants)
is computed here, in one place, by :func:`parameters`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from .exact import hertz_stiffness
from .plate import CLAMPED, FREE

MAX_CHUNK = 4096      # steps per launch at most (the length of a case's load table)
MAX_PROBES = 32       # probes recorded inside a launch

# The per-case parameter table (the field Program.par): its columns by name, in order, with their
# widths and meanings. The column indices (DX = 0, DY = 1, ..., CLAMP + k for edge k) are assigned
# from this schema below, never written by hand: a new parameter is one line here (and its value
# in :func:`parameters`). The grid and its edges are run-time data of the row, not compiled code.
PARAMETERS = (
    ("DX", 1, "x spacing dx [m]"),
    ("DY", 1, "y spacing dy [m] (a beam: its width ly)"),
    ("INV_DX", 1, "1 / dx [1/m]"),
    ("INV_DY", 1, "1 / dy [1/m]"),
    ("D_DX", 1, "D / dx: a bending joint's stiffness per unit width along x [N m / m]"),
    ("D_DY", 1, "D / dy [N m / m]"),
    ("NU_D_DXDY", 1, "nu D / (dx dy): the Poisson coupling of the bending joints [N / m]"),
    ("KT", 1, "kt = 2 (1 - nu) D / (dx dy): a twist cell's T = kt c [N / m]"),
    ("RHO_H", 1, "rho h: mass per unit area [kg / m^2]"),
    ("LY", 1, "ly: the plate's (a beam's) width [m]"),
    ("DT", 1, "the time step [s]"),
    ("M0W", 1, "M0 = sigma_0 h^2 / 6: a joint's first-yield moment per unit width [N m / m]"),
    ("TH0X", 1, "theta_0 = M0 dx / D: an x joint's first-yield angle [rad]"),
    ("TH0Y", 1, "theta_0 of a y joint [rad]"),
    ("THDX", 1, "theta_d: an x joint's fracture angle (eq. 14) [rad]"),
    ("THDY", 1, "theta_d of a y joint [rad]"),
    ("BALL_R", 1, "the ball's radius [m]"),
    ("BALL_M", 1, "the ball's mass [kg]"),
    ("R_E", 1, "the element (contact sphere) radius [m]"),
    ("K_C", 1, "the contact constant: K of F = K delta^(3/2) (Hertz) or k of F = k delta"),
    ("WIN", 1, "half-width of the contact search window, in points along x"),
    ("WIN_Y", 1, "the same along y (0 for a beam)"),
    ("HERTZ", 1, "1: Hertz contact, 0: linear"),
    ("ELEMENT_MODE", 1, "what fails: 0 a joint, 1 its element"),
    ("EH", 1, "E h / (1 - nu^2): the membrane's axial stiffness per unit width [N / m]"),
    ("GH", 1, "G h: the membrane's shear stiffness per unit width [N / m]"),
    ("NODE_MASS", 1, "0: tributary masses rho h a_i b_j; else the mass of every node [kg] (element spheres)"),
    ("VANISH", 1, "1: a failed element no longer meets the ball"),
    ("TH0T", 1, "a twist cell's first-yield cross difference 2 M0W / kt [m] (twisting='plastic')"),
    ("THICK", 1, "the thickness h [m] (the layered sections)"),
    ("SIG0", 1, "the yield stress sigma_0 [Pa] (0: elastic)"),
    ("EPS_D", 1, "the fracture surface strain of the x links' sections (fracture_toughness: per link length)"),
    ("EPS_DY", 1, "the same of the y links"),
    ("THIX", 1, "a softening hinge's initiation angle theta_i, x joints [rad] (Physics.softening)"),
    ("THIY", 1, "theta_i of the y joints [rad]"),
    ("DSX", 1, "a softening hinge's span Delta, x joints [rad] (breaks at theta_i + Delta)"),
    ("DSY", 1, "Delta of the y joints [rad]"),
    ("NUEH", 1, "nu E h / (1 - nu^2): the plane-stress membrane's coupling [N / m]"),
    ("HARD_K", 1, "the fibres' hardening: H [Pa] (linear) or B [Pa] (power law)"),
    ("HARD_N", 1, "the power law's exponent n"),
    ("RATE_D", 1, "Cowper-Symonds D [1/s]"),
    ("RATE_Q", 1, "Cowper-Symonds q"),
    ("EPS_PF", 1, "the fibres' fracture plastic strain (Physics.plastic_fracture)"),
    ("NL_QX", 1, "fracture_length l: the ratio q = exp(-2 dx^2 / l^2) of the averaging weights along x"),
    ("NL_QY", 1, "the same along y"),
    ("NL_RX", 1, "fracture_length: the averaging's reach along x, the points closer than l"),
    ("NL_RY", 1, "the same along y (0 for a beam)"),
    ("NX", 1, "points along x"),
    ("NY", 1, "points along y (1: a beam)"),
    ("CLAMP", 4, "edge k = 0..3 (x0, x1, y0, y1): 1 if clamped"),
    ("FIXED", 4, "edge k: 1 if w = 0 there (clamped or simply supported)"),
    ("HELD", 4, "edge k in-plane (von Karman): 1 held (u = v = 0), 2 sliding (the normal component 0), 0 free"),
)


def _columns(schema) -> tuple:
    """({name: first column}, number of columns) of a parameter schema."""
    first, k = {}, 0
    for name, width, _ in schema:
        if name in first or not name.isidentifier() or width < 1:
            raise ValueError(f"parameter schema: column {name!r} of width {width} repeats a name or is not valid")
        first[name] = k
        k += width
    return first, k


COLUMN, N_PARAMS = _columns(PARAMETERS)
globals().update(COLUMN)   # DX, DY, ..., CLAMP, FIXED, HELD: the first column of each name


def load_slots(n_loads: int) -> int:
    """Point-load slots compiled for n_loads loads: 0 without loads, else a power of two >= 4, so
    that scenes with one to four loads share one program."""
    return 0 if n_loads == 0 else max(4, 1 << (int(n_loads) - 1).bit_length())


@dataclass(frozen=True)
class Physics:
    """What decides the generated code: the key of the compiled-program cache (taichi_dem.sim.program).

    beam: one row of points (no y joints, no twist cells); plastic, breakable: which joint law is
    compiled; poisson: the Poisson coupling of the bending joints (nu != 0); ball: a rigid ball;
    load_slots: point-load slots (0: none; see :func:`load_slots`); stepping: "fused" (many steps
    per launch, serial per case) or "per_step" (one parallel launch per step); precision: "f64" or
    "f32"; kinematics: "small" (w only) or "von_karman" (in-plane u, v and membrane joints);
    pressure: a uniform pressure (one more load-table column); plastic_twist: twisting joints
    follow the moment law (Case twisting="plastic"); softening: the bending joints soften from the
    fracture strain's angle until they have dissipated the fracture toughness (a material with
    yield_stress, fracture_strain and fracture_toughness); hardening: "none", "linear" or "power",
    the isotropic hardening of the layered sections' fibres; rate: their Cowper-Symonds rate law;
    plastic_fracture: the section points break on a fibre's accumulated plastic strain;
    von_mises: a plate's section points carry plane stress in von Mises fibres (Material.von_mises);
    section: "layered", "stress_resultant" or "resultant" (Case.section: von Karman links as the paper's joints beside
    elastic-plastic axial links, no section points); supports: points held at w = 0 wherever they
    lie (Plate.supports: a per-point mask the node update reads); fracture_length: the joints break
    on their strains averaged over a length in metres (Material.fracture_length,
    sim.forces.fracture_length).

    The grid size, the edges, the number of cases and every parameter are run-time data: one
    program serves every grid that fits its box of fields (Program.box), every set of edges and
    any number of cases up to its capacity.
    """

    beam: bool
    plastic: bool
    breakable: bool
    poisson: bool
    ball: bool
    load_slots: int
    stepping: str
    precision: str = "f64"
    kinematics: str = "small"
    pressure: bool = False
    plastic_twist: bool = False
    softening: bool = False
    hardening: str = "none"
    rate: bool = False
    plastic_fracture: bool = False
    von_mises: bool = False
    section: str = "layered"
    supports: bool = False
    fracture_length: bool = False

    @property
    def von_karman(self) -> bool:
        return self.kinematics == "von_karman"

    @property
    def sections(self) -> bool:
        """von Karman kinematics with plasticity or fracture (section="layered"): the links between
        the points are section-integrated (sim.forces.membrane, taichi_dem.sim.forces.section), not
        the joints of small mode."""
        return (self.von_karman and (self.plastic or self.breakable) and self.section in ("layered", "stress_resultant")) \
            or self.von_mises

    @property
    def stress_resultant(self) -> bool:
        """The links' section points yield on one surface in (N, M) (section="stress_resultant",
        sim.forces.stress_resultant), not through fibres."""
        return self.sections and self.section == "stress_resultant"

    @property
    def resultant(self) -> bool:
        """von Karman with section="resultant": small mode's joints (their plasticity and fracture)
        beside axial links that yield in N and lose half their force per broken end joint."""
        return self.von_karman and (self.plastic or self.breakable) and self.section == "resultant"

    @property
    def plastic_joints(self) -> bool:
        """Small mode's moment-angle joints with plasticity (not the layered sections)."""
        return self.plastic and not self.sections

    @property
    def axial_yield(self) -> bool:
        """section="resultant" links that yield in N (their plastic strains)."""
        return self.resultant and self.plastic

    @property
    def axial_cuts(self) -> bool:
        """section="resultant" links cut an end at a time by the broken joints there."""
        return self.resultant and self.breakable

    @property
    def gathered(self) -> bool:
        """von Karman links and cells that sum their forces on the nodes in their own row's pass
        (the elastic joints and the resultant links; not the section points, not Poisson's cells)."""
        return self.von_karman and not self.sections and not self.poisson


@dataclass(frozen=True)
class Structure:
    """A group of cases that step together: their :class:`Physics` and their grid.

    physics: what is compiled; shape: (nx, ny); edges: codes of x0, x1, y0, y1 (plate.FREE,
    SIMPLY_SUPPORTED, CLAMPED; a beam's y edges are FREE); inplane: the in-plane condition of
    x0, x1, y0, y1 ("held", "sliding", "free"; von_karman, all "free" in small mode); n_loads:
    number of point loads; supports: Plate.supports, the (i, j) held at w = 0 (cases of one
    structure share them). Only ``physics`` is compiled; the rest is data.
    """

    physics: Physics
    shape: tuple
    edges: tuple
    n_loads: int
    inplane: tuple = ("free", "free", "free", "free")
    supports: tuple = ()

    @property
    def stepping(self) -> str:
        return self.physics.stepping

    @property
    def von_karman(self) -> bool:
        return self.physics.von_karman

    @property
    def sections(self) -> bool:
        return self.physics.sections

    @property
    def nx(self) -> int:
        return self.shape[0]

    @property
    def ny(self) -> int:
        return self.shape[1]

    @property
    def beam(self) -> bool:
        return self.shape[1] == 1

    @property
    def nodes(self) -> int:
        return self.shape[0] * self.shape[1]


def structure_of(case, stepping: str, precision: str = "f64") -> Structure:
    """The :class:`Structure` of a :class:`~taichi_dem.Case`."""
    p = case.plate
    mat = p.material
    beam = p.is_beam
    edges = (p.edge_code("x0"), p.edge_code("x1"),
             FREE if beam else p.edge_code("y0"), FREE if beam else p.edge_code("y1"))
    vk = case.kinematics == "von_karman"
    inplane = tuple(p.inplane[e] if vk else "free" for e in ("x0", "x1", "y0", "y1"))
    physics = Physics(beam=beam, plastic=bool(mat.plastic), breakable=bool(mat.breakable),
                      poisson=(not beam and mat.poisson != 0.0), ball=case.ball is not None,
                      load_slots=load_slots(len(case.loads)), stepping=stepping, precision=precision,
                      kinematics=case.kinematics, pressure=case.pressure is not None,
                      plastic_twist=case.plastic_twisting, softening=bool(mat.softening),
                      hardening=mat.hardening_kind, rate=mat.rate is not None,
                      plastic_fracture=mat.fracture_plastic_strain is not None,
                      von_mises=not beam and mat.von_mises, section=case.section, supports=bool(p.supports),
                      fracture_length=mat.fracture_length is not None)
    return Structure(physics=physics, shape=tuple(p.shape), edges=edges, n_loads=len(case.loads),
                     inplane=inplane, supports=p.supports)


def contact_constant(case) -> float:
    """K of F = K delta^(3/2) (Hertz: 4/3 E* sqrt(R*)) or k of F = k delta (linear) [N/m^1.5 or N/m]."""
    ball, p = case.ball, case.plate
    if ball.contact_law != "hertz":
        return float(ball.contact_stiffness)
    nu = 0.0 if p.is_beam else p.material.poisson
    e_star = ball.contact_modulus if ball.contact_modulus is not None else p.material.young / (1.0 - nu**2)
    r_e = case.element_radius
    r_star = ball.radius * r_e / (ball.radius + r_e)
    return float(hertz_stiffness(e_star, r_star))


def joint_work(theta: float, k: float, theta0: Optional[float], m0: Optional[float]) -> float:
    """Work per unit width [J/m] of a joint of stiffness k per unit width [N m/m] taken
    monotonically to the angle theta along its backbone: 1/2 k theta^2 while elastic (theta0 None:
    no yield), else 1/2 M0 theta_0 + int_{theta_0}^{theta} 1.5 M0 (1 - theta_0^2 / (3 t^2)) dt
    (eq. 12) = 1.5 M0 theta - 1.5 M0 theta_0 + 0.5 M0 theta_0^2 / theta."""
    theta = abs(theta)
    if theta0 is None or theta <= theta0:
        return 0.5 * k * theta * theta
    return m0 * (1.5 * theta - 1.5 * theta0 + 0.5 * theta0 * theta0 / theta)


def joint_law(mat, rigidity: float, d: float, h: float) -> tuple:
    """(k, theta_0, M0) per unit width of a bending joint of length d [m]: k = D / d, and with a
    yield stress M0 = sigma_0 h^2 / 6, theta_0 = M0 / k (eq. 11); (k, None, None) if elastic."""
    k = rigidity / d
    if not mat.plastic:
        return k, None, None
    m0 = mat.yield_stress * h**2 / 6.0
    return k, m0 / k, m0


def backbone_moment(theta: float, k: float, theta0: Optional[float], m0: Optional[float]) -> float:
    """M_bb per unit width [N m/m] at the angle theta on the backbone: k theta while elastic, then
    eq. 12, 1.5 M0 (1 - (theta_0 / theta)^2 / 3) (the kernels' sim.forces.plasticity.backbone_moment)."""
    theta = abs(theta)
    if theta0 is None or theta <= theta0:
        return k * theta
    return 1.5 * m0 * (1.0 - (theta0 / theta) ** 2 / 3.0)


def softening_hinge(mat, rigidity: float, d: float, h: float) -> tuple:
    """(theta_i, Delta) of a softening bending joint of length d [m] (``mat.softening``): it yields
    along eq. 12 up to the paper's angle theta_i = 2 eps_d d / h, then its moment falls linearly
    from M_i = M_bb(theta_i) to zero over Delta, where it breaks, so that its whole work is G_c h
    per unit width: W(theta_i) + M_i Delta / 2 = G_c h (:func:`joint_work`). Where W(theta_i) is
    already G_c h or more (coarse grids) Delta is 1e-9 theta_i: it breaks at theta_i, the paper's rule."""
    theta_i = 2.0 * mat.fracture_strain * d / h
    law = joint_law(mat, rigidity, d, h)
    rest = mat.fracture_toughness * h - joint_work(theta_i, *law)
    # (a Delta of 1e-9 theta_i where there is nothing left to soften: the moment drops to zero
    # within a step, and the softening functions never divide by zero)
    return theta_i, max(1e-9 * theta_i, 2.0 * rest / backbone_moment(theta_i, *law))


def critical_angle(mat, rigidity: float, d: float, h: float) -> float:
    """theta_d of a bending joint of length d [m] (small mode): the paper's 2 eps_d d / h (eq. 14);
    with ``mat.fracture_toughness`` alone the angle at which the joint's work along its backbone
    (:func:`joint_work`, k = D / d per unit width) is G_c h, the energy of the crack of area
    (width x h) its break opens; with both (a softening hinge) theta_i + Delta of
    :func:`softening_hinge`, where its moment has fallen to zero."""
    if mat.softening:
        return sum(softening_hinge(mat, rigidity, d, h))
    if mat.fracture_toughness is None:
        return 2.0 * mat.fracture_strain * d / h
    k, theta0, m0 = joint_law(mat, rigidity, d, h)
    target = mat.fracture_toughness * h                  # [J/m] per unit joint width
    theta_el = math.sqrt(2.0 * target / k)
    if theta0 is None or theta_el <= theta0:          # elastic, or it breaks before it yields
        return theta_el
    # 1.5 theta^2 - (1.5 theta_0 + g) theta + 0.5 theta_0^2 = 0, g = G_c h / M0: the larger root
    b = 1.5 * theta0 + target / m0
    return (b + math.sqrt(b * b - 3.0 * theta0 * theta0)) / 3.0


def critical_strain(mat, d: float, h: float) -> float:
    """Fracture surface strain of the section points of a link of length d [m] (von Karman mode):
    the material's eps_d, or with ``mat.fracture_toughness`` the uniaxial strain at which a fibre has
    taken G_c / d per unit volume (the crack band of one link): sqrt(2 G_c / (E d)) elastic, and
    G_c / (d sigma_0) + sigma_0 / (2 E) once it yields (elastic-perfectly plastic fibres; with
    hardening, on the static hardening curve: :meth:`Material.uniaxial_strain_at_energy`)."""
    if mat.fracture_toughness is None:
        return mat.fracture_strain
    return mat.uniaxial_strain_at_energy(mat.fracture_toughness / d)


def parameters(case, dt: float) -> np.ndarray:
    """The parameter row of one case (N_PARAMS floats; see the column names above)."""
    p = case.plate
    mat = p.material
    beam = p.is_beam
    dx, dy, h, D = float(p.dx), float(p.dy), float(p.thickness), float(p.rigidity)
    nu = 0.0 if beam else float(mat.poisson)
    row = np.zeros(N_PARAMS)
    row[DX], row[DY] = dx, dy
    row[INV_DX], row[INV_DY] = 1.0 / dx, 1.0 / dy
    row[D_DX], row[D_DY] = D / dx, D / dy
    row[NU_D_DXDY] = nu * D / (dx * dy)
    row[KT] = 2.0 * (1.0 - nu) * D / (dx * dy)      # twist: T = kt * c [N]
    row[RHO_H] = mat.density * h
    row[NODE_MASS] = case.sphere_mass if case.element_mass == "sphere" else 0.0   # 0: rho h a_i b_j
    row[LY] = float(p.size[1])
    row[DT] = float(dt)
    row[NX], row[NY] = p.shape
    edges = ("x0", "x1") if beam else ("x0", "x1", "y0", "y1")
    for k, e in enumerate(edges):
        code = p.edge_code(e)
        row[CLAMP + k] = float(code == CLAMPED)
        row[FIXED + k] = float(code != FREE)
        # in-plane: 1 held (u = v = 0), 2 sliding (the normal component 0), 0 free or small mode
        row[HELD + k] = {"held": 1.0, "sliding": 2.0}.get(p.inplane[e], 0.0) if case.kinematics == "von_karman" else 0.0
    if case.kinematics == "von_karman" or (not beam and mat.von_mises):   # (von Mises points: E, nu from EH, NUEH)
        # membrane joints: axial N = E h b eps / (1 - nu^2) [N] (a beam: E h b eps), in-plane shear
        # T = G h dx dy gamma, G = E / (2 (1 + nu)); the cells couple eps_x and eps_y with nu E h / (1 - nu^2)
        row[EH] = mat.young * h / (1.0 - nu * nu)
        row[GH] = mat.young / (2.0 * (1.0 + nu)) * h
        row[NUEH] = nu * row[EH]
        row[THICK] = h
        row[SIG0] = mat.yield_stress if mat.plastic else 0.0
        row[HARD_K], row[HARD_N], row[RATE_D], row[RATE_Q] = mat.fibre_law()
        if mat.fracture_plastic_strain is not None:
            row[EPS_PF] = mat.fracture_plastic_strain
        if mat.fracture_strain is not None or mat.fracture_toughness is not None:
            row[EPS_D], row[EPS_DY] = critical_strain(mat, dx, h), critical_strain(mat, dy, h)
    if mat.plastic:
        # M0 per unit joint width, theta_0 = M0/k = 2 sigma_0 d / (E h)   (eq. 11)
        row[M0W] = mat.yield_stress * h**2 / 6.0
        row[TH0X] = row[M0W] * dx / D
        row[TH0Y] = row[M0W] * dy / D
        # twist cell in (c, T): T = kt c = 2 m_xy, capped by the same M0 per unit width: first
        # yield at T = 2 M0W, i.e. c_0 = 2 M0W / kt (used with twisting="plastic")
        if not beam:
            row[TH0T] = 2.0 * row[M0W] / row[KT]
    if mat.breakable:
        if mat.fracture_plastic_strain is None:   # the joints' angles (small mode); unused by section points
            row[THDX] = critical_angle(mat, D, dx, h)
            row[THDY] = critical_angle(mat, D, dy, h)
        if mat.fracture_length is not None:   # the joints' strains averaged over l (g(r) = exp(-2 r^2 / l^2))
            l = float(mat.fracture_length)
            # (the reach: the neighbours closer than l, whose weights are not 0)
            row[NL_QX], row[NL_RX] = math.exp(-2.0 * dx * dx / (l * l)), math.ceil(l / dx * (1.0 - 1e-12)) - 1
            if not beam:
                row[NL_QY], row[NL_RY] = math.exp(-2.0 * dy * dy / (l * l)), math.ceil(l / dy * (1.0 - 1e-12)) - 1
        if mat.softening:
            row[THIX], row[DSX] = softening_hinge(mat, D, dx, h)
            row[THIY], row[DSY] = softening_hinge(mat, D, dy, h)
        row[ELEMENT_MODE] = float(case.breaks_elements)   # what fails: a joint (0) or its element (1)
        # a failed element no longer meets the ball (1) or keeps its contact sphere (0)
        row[VANISH] = float(case.breaks_elements and case.failed_elements == "vanish")
    if case.ball is not None:
        b = case.ball
        row[BALL_R], row[BALL_M], row[R_E] = b.radius, b.mass, case.element_radius
        row[K_C] = contact_constant(case)
        row[HERTZ] = float(b.contact_law == "hertz")       # F = K delta^(3/2) (1) or k delta (0)
        reach = b.radius + case.element_radius
        row[WIN] = math.ceil(reach / dx) + 1
        row[WIN_Y] = 0 if beam else math.ceil(reach / dy) + 1
    return row
