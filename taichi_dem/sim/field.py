"""What a force term allocates: its per-node (and per-link) state, declared where the force is.

A :class:`Field` is a name the Program gives the field (``prog.<name>``), its type, its width (1:
one value per node, the node fields, cut to a case's grid; k > 1: k values per node, the link
fields of the layered sections) and the value of a fresh case (``reset``): a number, the name of a
parameter column (structure.PARAMETERS) whose value the case starts from, or None where the field
is set otherwise (the initial state, the supports' own kernel), and whether it is *state*: what a
checkpoint holds and a run continues from (a field each step recomputes before it reads it, or
one the case's set-up writes, is not). Every field has a leading case axis and the Program's box
of nodes (sim.program).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Union

from ..model.structure import COLUMN

REAL, I32 = "real", "i32"


@dataclass(frozen=True)
class Field:
    name: str
    dtype: str = REAL                          # REAL (the run's precision, f64 by default) or I32
    reset: Optional[Union[float, int, str]] = 0   # a fresh case's value, a parameter column, or None
    width: int = 1                             # values per node (1: a node field)
    meaning: str = ""
    state: bool = True                         # held by a checkpoint

    def __post_init__(self):
        if self.dtype not in (REAL, I32):
            raise ValueError(f"Field {self.name!r}: dtype must be {REAL!r} or {I32!r}, got {self.dtype!r}")
        if isinstance(self.reset, str) and self.reset not in COLUMN:
            raise ValueError(f"Field {self.name!r}: reset {self.reset!r} is not a parameter column "
                             f"(structure.PARAMETERS)")
        if self.width < 1:
            raise ValueError(f"Field {self.name!r}: width must be >= 1, got {self.width}")
