"""taichi_dem: dynamic bending, plasticity and fracture of thin plates by the Distinct Element
Method of Arai et al. (2017), in Taichi kernels for the CPU and GPUs.

Importing has no side effects: Taichi is initialised by :func:`init` (or by the first
:class:`Simulation`, on the CPU).
"""
from .backend import init
from . import stop
from .ball import RigidBall
from .case import Case
from .checkpoint import load
from .ensemble import Ensemble
from .loads import PointLoad, PressureLoad
from .material import Material
from .plate import Plate
from .results import Result
from .simulation import InstabilityError, Simulation

__version__ = "0.1.0"
__all__ = ["init", "Material", "Plate", "PointLoad", "PressureLoad", "RigidBall", "Simulation", "Result",
           "InstabilityError", "Case", "Ensemble", "load", "stop", "__version__"]
