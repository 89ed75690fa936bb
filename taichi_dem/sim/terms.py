"""The force terms of a step, in the order a step applies them: one list, read by both drivers.

A step of a case is a sequence of passes over its grid, one per *term*: a force (the bending joints,
the twisting joints, the membrane links, the ball's contact, the equivalent shear that updates the
nodes) or a piece of bookkeeping a force needs (elements that fail as a whole, the count of broken
joints). Each term is a ``ti.func`` of :class:`~taichi_dem.sim.program.Program` (written in the
term's force module, ``sim/forces/``) with one signature, ``(c, prm, i, mode, rec, adv)``: case
``c``, its parameter row ``prm``, row ``i`` of its grid (the ball's contact: the case as a whole),
the pass's mode (compile time, ``sim.ledger``: STEP, DIAGNOSE, OPERATOR, MOMENTS), whether the pass
records the diagnostics (``rec``) and whether it advances the state (``adv``).

``TERMS`` below is the order of a step; the fused driver (each case serially, every row of a term
before the next term) and the per-step driver (one parallel loop over (case, row) per term) both
loop over :func:`terms_of` the physics and the mode, so the order and the guards are written once,
here. A term says which physics needs it, in which passes it runs, and over what:

- ``needs(physics)``: in the time step and the diagnostics (STEP, DIAGNOSE);
- ``linear(physics)``: in the linear elastic operator (OPERATOR: the stiffness K w, for the time
  step's estimate and the statics), whatever the joint law; ``moment``: also in the elastic moments
  of the initial state (MOMENTS: the start of a breakable plate, no node update);
- ``over``: ``ROWS`` (rows 0 .. nx - 1), ``CELLS`` (rows 0 .. nx - 2: the twist cells) or ``CASE``;
- ``recording``: only in a pass that records (its result is a diagnostic, not a force);
- ``updates_nodes``: the node update (equivalent shear and the leapfrog step): returns 1 where a new
  deflection is not finite;
- ``fields(physics)``: the per-node state it owns (:class:`~taichi_dem.sim.field.Field`: name, type,
  width, a fresh case's value), declared in its force module; the Program allocates the fields of
  every term for the physics (a term that reads another's fields does not declare them), resets them
  for a fresh case, and a checkpoint holds those of them that are state
  (Field.state).

A new force is one entry here and its ``ti.func`` and fields in its force module (plus its inputs
and parameters in model/: docs/layout.md says where each goes).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from .forces.bending import bending_fields, failed_fields
from .forces.contact import contact_fields
from .forces.fracture_length import fracture_length_fields
from .forces.membrane import link_strain_fields, membrane_fields, section_fields
from .forces.shear import node_fields
from .forces.twisting import twisting_fields
from .ledger import DIAGNOSE, MOMENTS, OPERATOR, STEP

ROWS, CELLS, CASE = "rows", "cells", "case"


def _never(physics) -> bool:
    return False


def _none(physics) -> list:
    return []


@dataclass(frozen=True)
class Term:
    """One pass of a step (see the module's docstring)."""

    name: str                        # what it is, in words
    func: str                        # its ti.func on the Program: (c, prm, i, mode, rec, adv)
    needs: Callable                  # physics -> bool: in the time step and the diagnostics
    linear: Callable = _never        # physics -> bool: in the linear elastic operator
    moment: bool = False             # also in the elastic moments of the initial state (MOMENTS)
    over: str = ROWS                 # ROWS, CELLS or CASE
    recording: bool = False          # only in passes that record the diagnostics
    updates_nodes: bool = False      # the node update: returns 1 where a deflection is not finite
    fields: Callable = _none         # physics -> [Field]: the per-node state it owns

    @property
    def less(self) -> int:
        """Rows of the grid the term leaves out at its end (a twist cell spans two rows)."""
        return 1 if self.over == CELLS else 0

    def runs(self, physics, mode) -> bool:
        """Whether the term takes part in a pass of ``mode`` of ``physics``."""
        if mode in (STEP, DIAGNOSE):
            return bool(self.needs(physics))
        if mode == OPERATOR:
            return bool(self.linear(physics))
        if mode == MOMENTS:
            return self.moment and bool(self.linear(physics))
        raise ValueError(f"mode must be one of STEP, DIAGNOSE, OPERATOR, MOMENTS ({STEP}-{MOMENTS}), got {mode!r}")


TERMS = (
    # elements that fail as a whole (fracture_mode="element"): every joint of a failed node breaks
    Term("failed elements", "failed_elements", needs=lambda S: S.breakable and not S.sections,
         fields=failed_fields),
    Term("failed elements of the sections", "failed_section_elements",
         needs=lambda S: S.breakable and S.sections and not S.von_mises),
    # von Karman with plasticity or fracture (layered sections, von Mises points): the links'
    # section points, then the bending joints their moments make
    Term("section points", "section_points", needs=lambda S: S.sections, fields=section_fields),
    Term("section joints", "section_joints", needs=lambda S: S.sections),
    # section="resultant": the links' strains, a pass ahead of the joints that read them
    Term("link strains", "link_strains", needs=lambda S: S.resultant, fields=link_strain_fields),
    # Material.fracture_length: the joints' strains, averaged along y, then along x (a joint breaks
    # where the average reaches its fracture strain)
    Term("joint strains", "joint_strains", needs=lambda S: S.fracture_length, fields=fracture_length_fields),
    Term("strain smoothing", "strain_smoothing", needs=lambda S: S.fracture_length),
    Term("nonlocal strain", "nonlocal_strain", needs=lambda S: S.fracture_length),
    Term("bending joints", "bending_joints", needs=lambda S: not S.sections, linear=lambda S: True, moment=True,
         fields=bending_fields),
    Term("broken joints", "broken_joints", needs=lambda S: S.breakable, recording=True),
    # (von Mises points carry the cells' twisting moments themselves)
    Term("twisting joints", "twisting_joints", needs=lambda S: not S.beam and not S.von_mises,
         linear=lambda S: not S.beam, moment=True, over=CELLS, fields=twisting_fields),
    Term("membrane links", "membrane_links", needs=lambda S: S.von_karman and not S.von_mises,
         fields=membrane_fields),
    Term("ball contact", "ball_contact", needs=lambda S: S.ball, over=CASE, fields=contact_fields),
    Term("equivalent shear", "equivalent_shear", needs=lambda S: True, linear=lambda S: True, updates_nodes=True,
         fields=node_fields),
)


def terms_of(physics, mode) -> list:
    """The terms of a pass of ``mode`` of ``physics``, in the order of a step."""
    return [t for t in TERMS if t.runs(physics, mode)]


def fields_of(physics) -> list:
    """The per-node fields of ``physics``: the node update's (the motion) first, then the other
    terms' in the order of a step. A name declared twice is an error."""
    out, seen = [], {}
    for t in sorted(TERMS, key=lambda t: not t.updates_nodes):
        for f in t.fields(physics):
            if f.name in seen:
                raise ValueError(f"field {f.name!r} declared by the terms {seen[f.name]!r} and {t.name!r}")
            seen[f.name] = t.name
            out.append(f)
    return out
