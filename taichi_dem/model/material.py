"""Material of the plate: elastic constants, optional yield stress and a fracture rule."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

from .._checks import require_real


@dataclass(frozen=True)
class Material:
    """Isotropic plate material.

    young:           E, Young's modulus [Pa], > 0.
    density:         rho [kg/m^3], > 0.
    poisson:         nu, Poisson's ratio, -1 < nu < 0.5 (the paper uses 0). Plates use
                     D = E h^3 / (12 (1 - nu^2)); beams ignore nu.
    yield_stress:    sigma_0 [Pa] or None (elastic). Switches on the elastic-perfectly plastic
                     moment-angle law of eqs. (8)-(12).
    fracture_strain: eps_d, bending surface strain at fracture (eq. 14), or None. The paper's rule:
                     a joint of length d breaks at the angle theta_d = 2 eps_d d / h, so the
                     energy a broken joint dissipates per unit crack area shrinks with the grid.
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

    def __post_init__(self):
        object.__setattr__(self, "young", require_real("Material.young", self.young, positive=True))
        object.__setattr__(self, "density", require_real("Material.density", self.density, positive=True))
        object.__setattr__(self, "poisson", require_real("Material.poisson (Poisson's ratio, allowed -1 < nu < 0.5)",
                                                         self.poisson, low=-1.0, high=0.5,
                                                         low_open=True, high_open=True))
        if self.yield_stress is not None:
            object.__setattr__(self, "yield_stress",
                               require_real("Material.yield_stress", self.yield_stress, positive=True))
            if self.poisson != 0.0:
                raise ValueError(
                    f"Material.poisson must be 0 when yield_stress is given (the paper's moment-angle "
                    f"law, eqs. 8-12, is derived for nu = 0), got poisson={self.poisson!r}")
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

    @property
    def plastic(self) -> bool:
        return self.yield_stress is not None

    @property
    def softening(self) -> bool:
        """A softening hinge: fracture_strain (where it starts) and fracture_toughness (what it takes)."""
        return self.fracture_strain is not None and self.fracture_toughness is not None

    @property
    def breakable(self) -> bool:
        return self.fracture_strain is not None or self.fracture_toughness is not None
