"""Material of the plate: elastic constants, optional yield stress (with hardening and strain-rate
dependence of the layered sections' fibres) and a fracture rule."""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Optional, Union

from .._checks import require_real


@dataclass(frozen=True)
class LinearHardening:
    """Linear isotropic hardening of a fibre: sigma_y = sigma_0 + H eps_p, eps_p its accumulated
    (equivalent) plastic strain. modulus: H = d sigma_y / d eps_p [Pa], >= 0 (the tangent modulus of
    the uniaxial stress-strain curve is E H / (E + H))."""

    modulus: float

    def __post_init__(self):
        object.__setattr__(self, "modulus",
                           require_real("LinearHardening.modulus (H [Pa])", self.modulus, nonnegative=True))

    def stress(self, sigma0: float, a: float) -> float:
        """sigma_y [Pa] after an accumulated plastic strain a."""
        return sigma0 + self.modulus * a

    def work(self, sigma0: float, a: float) -> float:
        """int_0^a sigma_y da' [J/m^3]."""
        return sigma0 * a + 0.5 * self.modulus * a * a


@dataclass(frozen=True)
class PowerHardening:
    """Power-law isotropic hardening of a fibre (Ludwik; the static part of Johnson-Cook's law):
    sigma_y = sigma_0 + B eps_p^n, eps_p its accumulated plastic strain. coefficient: B [Pa] >= 0;
    exponent: n, 0 < n <= 1. Example, aluminium 6061-T6: sigma_0 = 324 MPa, B = 114 MPa, n = 0.42."""

    coefficient: float
    exponent: float

    def __post_init__(self):
        object.__setattr__(self, "coefficient",
                           require_real("PowerHardening.coefficient (B [Pa])", self.coefficient, nonnegative=True))
        object.__setattr__(self, "exponent",
                           require_real("PowerHardening.exponent (n, allowed 0 < n <= 1)", self.exponent,
                                        low=0.0, high=1.0, low_open=True))

    def stress(self, sigma0: float, a: float) -> float:
        return sigma0 + self.coefficient * a**self.exponent

    def work(self, sigma0: float, a: float) -> float:
        n = self.exponent
        return sigma0 * a + self.coefficient * a ** (n + 1.0) / (n + 1.0)


@dataclass(frozen=True)
class CowperSymonds:
    """Cowper-Symonds strain-rate dependence of a fibre's yield stress: sigma_y (1 + (r / D)^(1/q)),
    r the rate of its plastic strain [1/s] (a consistency viscoplastic law: a fibre below its static
    yield stress is elastic; one above it flows at the rate that makes its stress the dynamic
    yield stress). D [1/s] > 0, q > 0; mild steel: D = 40.4 /s, q = 5 (the yield stress doubles at
    r = D and is 2.9 times the static one at 1000 /s)."""

    D: float
    q: float

    def __post_init__(self):
        object.__setattr__(self, "D", require_real("CowperSymonds.D [1/s]", self.D, positive=True))
        object.__setattr__(self, "q", require_real("CowperSymonds.q", self.q, positive=True))

    def factor(self, rate: float) -> float:
        """sigma_dynamic / sigma_static at plastic strain rate ``rate`` [1/s]."""
        return 1.0 + (abs(rate) / self.D) ** (1.0 / self.q)


HARDENINGS = {"linear": LinearHardening, "power": PowerHardening}
YIELD_CRITERIA = ("uniaxial", "von_mises")


@dataclass(frozen=True)
class Material:
    """Isotropic plate material.

    young:           E, Young's modulus [Pa], > 0.
    density:         rho [kg/m^3], > 0.
    poisson:         nu, Poisson's ratio, -1 < nu < 0.5 (the paper uses 0). Plates use
                     D = E h^3 / (12 (1 - nu^2)); beams ignore nu.
    yield_stress:    sigma_0 [Pa] or None (elastic). Switches on the elastic-perfectly plastic
                     moment-angle law of eqs. (8)-(12) (small mode), the layered sections' fibres
                     (kinematics="von_karman").
    fracture_plastic_strain: eps_f, or None: fracture on the fibres' equivalent (accumulated)
                     plastic strain, the natural rule of the layered sections (von Karman mode or
                     von Mises points, with a yield_stress; instead of fracture_strain /
                     fracture_toughness): a
                     section point breaks once one of its fibres has flowed by eps_f in all.
    hardening:       None (perfectly plastic), a :class:`LinearHardening` or a :class:`PowerHardening`:
                     isotropic hardening of the fibres of the layered sections (von Karman mode,
                     or small mode with von Mises points; the paper's moment-angle joints of small
                     mode are perfectly plastic and refuse it).
    rate:            None (rate-independent) or a :class:`CowperSymonds`: the fibres' yield stress
                     rises with their plastic strain rate (where hardening is allowed).
    fracture_strain: eps_d, bending surface strain at fracture (eq. 14), or None. The paper's rule:
                     a joint of length d breaks at the angle theta_d = 2 eps_d d / h, so the
                     energy a broken joint dissipates per unit crack area shrinks with the grid.
    fracture_length: l [m], or None: the paper's strain rule with a length in metres (with
                     fracture_strain; the paper's joints: small mode, or von Karman with
                     section="resultant"). Each joint's surface strain, as a fraction of eps_d,
                     is averaged over the joints of its direction around it with the weight
                     g(x) g(y), g(r) = exp(-2 r^2 / l^2) - exp(-2) within l (a Gaussian of standard
                     deviation l/2 that falls to 0 at l); the joint breaks when the average reaches 1. The neighbourhood is the
                     same in metres on every grid, so the onset and path of the cracks stop
                     following the spacing once it is well below l; with l below the spacing the
                     rule is the paper's (l <= dx). A broken joint keeps, in the average, the strain it broke at.
    yield_criterion: None, "uniaxial" or "von_mises" (with a yield_stress). "uniaxial": each fibre
                     of a section carries the stress of its own direction, |sigma| <= sigma_y (the
                     paper's reading, nu = 0 only). "von_mises" (a plate, either kinematics; beams are
                     uniaxial anyway): the section points see the strains and curvatures of both
                     directions and their fibres carry plane stress inside the von Mises surface
                     (associated flow, plane-stress return; hardening and rate as above), so Poisson's
                     ratio acts in the plastic range too; in small mode the points see the curvatures
                     only and replace the paper's moment-angle joints. None: von Mises where
                     poisson != 0, else uniaxial.
    fracture_toughness: G_c, energy per unit area of crack [J/m^2], or None: fracture with a
                     length scale. Alone (without fracture_strain), each joint breaks at the angle
                     at which its own law, for its length, has taken G_c times the crack area it
                     opens (its width times h): the energy per unit crack area is G_c on every
                     grid, but the angle a joint takes before it breaks no longer falls with its
                     length. In von Karman mode with section points, a link of length d breaks at
                     the surface strain at which its fibres have taken G_c / d per unit volume in
                     uniaxial tension. With fracture_strain and a yield_stress (small mode): a
                     softening hinge, the crack band of one joint: a joint yields along eq. 12 up
                     to the paper's angle 2 eps_d d / h, then its moment falls linearly to zero,
                     where it breaks, over the angle that makes its whole work G_c per unit crack
                     area (the paper's rule wherever its angle already takes G_c or more).
    """

    young: float
    density: float
    poisson: float = 0.0
    yield_stress: Optional[float] = None
    fracture_strain: Optional[float] = None
    fracture_toughness: Optional[float] = None
    hardening: Optional[Union[LinearHardening, PowerHardening]] = None
    rate: Optional[CowperSymonds] = None
    fracture_plastic_strain: Optional[float] = None
    yield_criterion: Optional[str] = None
    fracture_length: Optional[float] = None

    def __post_init__(self):
        object.__setattr__(self, "young", require_real("Material.young", self.young, positive=True))
        object.__setattr__(self, "density", require_real("Material.density", self.density, positive=True))
        object.__setattr__(self, "poisson", require_real("Material.poisson (Poisson's ratio, allowed -1 < nu < 0.5)",
                                                         self.poisson, low=-1.0, high=0.5,
                                                         low_open=True, high_open=True))
        if self.yield_stress is not None:
            object.__setattr__(self, "yield_stress",
                               require_real("Material.yield_stress", self.yield_stress, positive=True))
        if self.fracture_strain is not None:
            object.__setattr__(self, "fracture_strain",
                               require_real("Material.fracture_strain", self.fracture_strain, positive=True))
        if self.fracture_toughness is not None:
            object.__setattr__(self, "fracture_toughness",
                               require_real("Material.fracture_toughness (G_c [J/m^2])", self.fracture_toughness, positive=True))
            if self.fracture_strain is not None and self.yield_stress is None:
                raise ValueError(
                    f"Material: fracture_strain and fracture_toughness together make a softening hinge, "
                    f"which needs a yield_stress (it softens from the moment-angle law's backbone); got "
                    f"fracture_strain={self.fracture_strain!r}, fracture_toughness={self.fracture_toughness!r}, "
                    f"yield_stress=None. Give one of the two for an elastic material")

        if self.fracture_plastic_strain is not None:
            object.__setattr__(self, "fracture_plastic_strain",
                               require_real("Material.fracture_plastic_strain (eps_f)", self.fracture_plastic_strain,
                                            positive=True))
            if self.yield_stress is None:
                raise ValueError(f"Material.fracture_plastic_strain ({self.fracture_plastic_strain!r}) needs a "
                                 f"yield_stress (the fibres break on the plastic strain they accumulate); got "
                                 f"yield_stress=None")
            if self.fracture_strain is not None or self.fracture_toughness is not None:
                raise ValueError(f"Material: fracture_plastic_strain ({self.fracture_plastic_strain!r}) is a fracture "
                                 f"rule of its own; give it without fracture_strain ({self.fracture_strain!r}) and "
                                 f"fracture_toughness ({self.fracture_toughness!r})")
        if self.fracture_length is not None:
            object.__setattr__(self, "fracture_length",
                               require_real("Material.fracture_length (l [m])", self.fracture_length, positive=True))
            if self.fracture_strain is None or self.fracture_toughness is not None \
                    or self.fracture_plastic_strain is not None:
                raise ValueError(f"Material.fracture_length ({self.fracture_length!r}) averages the strain of the "
                                 f"paper's rule: it needs fracture_strain and neither fracture_toughness nor "
                                 f"fracture_plastic_strain; got fracture_strain={self.fracture_strain!r}, "
                                 f"fracture_toughness={self.fracture_toughness!r}, "
                                 f"fracture_plastic_strain={self.fracture_plastic_strain!r}")
        if self.yield_criterion is not None:
            if self.yield_criterion not in YIELD_CRITERIA:
                raise ValueError(f"Material.yield_criterion = {self.yield_criterion!r}; allowed: None (von Mises "
                                 f"where poisson != 0, else uniaxial), {list(YIELD_CRITERIA)}")
            if self.yield_stress is None:
                raise ValueError(f"Material.yield_criterion ({self.yield_criterion!r}) needs a yield_stress; got "
                                 f"yield_stress=None")
            if self.yield_criterion == "uniaxial" and self.poisson != 0.0:
                raise ValueError(f"Material.yield_criterion='uniaxial' with poisson={self.poisson!r}: the uniaxial "
                                 f"fibres and the paper's moment-angle law carry one stress and are derived for "
                                 f"nu = 0; use yield_criterion='von_mises' (or None) for a plate with Poisson's ratio")
        if self.hardening is not None:
            if not isinstance(self.hardening, (LinearHardening, PowerHardening)):
                raise TypeError(f"Material.hardening must be None, a taichi_dem.LinearHardening or a "
                                f"taichi_dem.PowerHardening, got {self.hardening!r}")
            if self.yield_stress is None:
                raise ValueError(f"Material.hardening ({self.hardening!r}) needs a yield_stress (it raises the "
                                 f"yield stress sigma_0 as the fibres flow); got yield_stress=None")
        if self.rate is not None:
            if not isinstance(self.rate, CowperSymonds):
                raise TypeError(f"Material.rate must be None or a taichi_dem.CowperSymonds, got {self.rate!r}")
            if self.yield_stress is None:
                raise ValueError(f"Material.rate ({self.rate!r}) needs a yield_stress (it scales the yield "
                                 f"stress with the plastic strain rate); got yield_stress=None")

    @property
    def hardening_kind(self) -> str:
        """"none", "linear" or "power": what the fibres' law compiles."""
        for kind, cls in HARDENINGS.items():
            if isinstance(self.hardening, cls):
                return kind
        return "none"

    def fibre_law(self) -> tuple:
        """(kh, nh, D, q): the constants of the fibres' hardening (H and 1 linear, B and n power law)
        and rate law, 0 where the material has none (the kernels' law vector, sim.forces.section)."""
        kh = nh = rd = rq = 0.0
        if self.hardening_kind == "linear":
            kh, nh = self.hardening.modulus, 1.0
        elif self.hardening_kind == "power":
            kh, nh = self.hardening.coefficient, self.hardening.exponent
        if self.rate is not None:
            rd, rq = self.rate.D, self.rate.q
        return kh, nh, rd, rq

    def static_yield(self, a: float) -> float:
        """The fibres' static yield stress [Pa] after an accumulated plastic strain a."""
        return self.yield_stress if self.hardening is None else self.hardening.stress(self.yield_stress, a)

    def uniaxial_strain_at_energy(self, g: float) -> float:
        """The strain at which a fibre in monotonic uniaxial tension (rate-independent) has taken
        the energy g [J/m^3]: sqrt(2 g / E) while elastic; beyond, eps = sigma_y(a) / E + a with a
        the plastic strain at which sigma_y(a)^2 / (2 E) + int_0^a sigma_y = g."""
        e = self.young
        eps_el = math.sqrt(2.0 * g / e)
        if not self.plastic or eps_el <= self.yield_stress / e:
            return eps_el
        s0 = self.yield_stress
        if self.hardening is None:
            return g / s0 + s0 / (2.0 * e)

        def energy(a):
            return self.static_yield(a) ** 2 / (2.0 * e) + self.hardening.work(s0, a)

        lo, hi = 0.0, g / s0           # energy(hi) >= s0 hi = g
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if energy(mid) < g:
                lo = mid
            else:
                hi = mid
            if hi - lo <= 1e-15 * hi:
                break
        a = 0.5 * (lo + hi)
        return self.static_yield(a) / e + a

    def to_dict(self) -> dict:
        """JSON-able definition (the hardening and rate law with their kind), read by :meth:`from_dict`."""
        d = asdict(self)
        d["hardening"] = None if self.hardening is None else {"kind": self.hardening_kind, **asdict(self.hardening)}
        d["rate"] = None if self.rate is None else {"kind": "cowper_symonds", **asdict(self.rate)}
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "Material":
        d = dict(d)
        h = d.get("hardening")
        if h is not None:
            h = dict(h)
            d["hardening"] = HARDENINGS[h.pop("kind")](**h)
        r = d.get("rate")
        if r is not None:
            r = dict(r)
            r.pop("kind")
            d["rate"] = CowperSymonds(**r)
        return cls(**d)

    @property
    def plastic(self) -> bool:
        return self.yield_stress is not None

    @property
    def von_mises(self) -> bool:
        """The fibres carry plane stress inside the von Mises surface (yield_criterion "von_mises",
        or None with poisson != 0); else they carry uniaxial stress (the paper's nu = 0 reading)."""
        if not self.plastic:
            return False
        if self.yield_criterion is None:
            return self.poisson != 0.0
        return self.yield_criterion == "von_mises"

    @property
    def softening(self) -> bool:
        """A softening hinge: fracture_strain (where it starts) and fracture_toughness (what it takes)."""
        return self.fracture_strain is not None and self.fracture_toughness is not None

    @property
    def breakable(self) -> bool:
        return (self.fracture_strain is not None or self.fracture_toughness is not None
                or self.fracture_plastic_strain is not None)
