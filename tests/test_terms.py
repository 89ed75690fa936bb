"""The engine's shape (taichi_dem.sim.terms): a step is one ordered list of force terms that both
drivers loop over, each term declares the fields it owns, and a program allocates exactly those of
the terms its physics has, resets them to their declared values and checkpoints the state among
them. (That both drivers give the same answers is tests/test_stepping_paths.py.)"""
import dataclasses
import itertools

import numpy as np
import pytest

import taichi_dem as td
from taichi_dem.model.structure import COLUMN, Physics
from taichi_dem.sim.field import Field
from taichi_dem.sim.ledger import DIAGNOSE, MOMENTS, OPERATOR, STEP
from taichi_dem.sim.terms import CASE, TERMS, Term, fields_of, terms_of


def physics_variants():
    """Every combination of the compiled options that the package accepts (as Case does)."""
    out = []
    for beam, kin, plastic, breakable, poisson, ball, section, vm, twist, hard, sup in itertools.product(
            (False, True), ("small", "von_karman"), (False, True), (False, True), (False, True), (False, True),
            ("layered", "resultant"), (False, True), (False, True), ("none", "power"), (False, True)):
        if beam and (poisson or vm or twist):
            continue
        if vm and not (kin == "von_karman" and plastic and section == "layered"):
            continue
        if kin == "small" and (section == "resultant" or hard != "none"):
            continue
        S = Physics(beam=beam, plastic=plastic, breakable=breakable, poisson=poisson, ball=ball,
                    load_slots=4, stepping="fused", kinematics=kin, plastic_twist=twist, hardening=hard,
                    von_mises=vm, section=section, supports=sup)
        out.append(S)
        if breakable and not S.sections:   # the joints' strains averaged over a length (Material.fracture_length)
            out.append(dataclasses.replace(S, fracture_length=True))
    return out


PHYSICS = physics_variants()


def names(terms):
    return [t.name for t in terms]


def test_every_pass_ends_with_the_node_update_and_keeps_the_order_of_a_step():
    order = names(TERMS)
    for S in PHYSICS:
        for mode in (STEP, DIAGNOSE, OPERATOR, MOMENTS):
            got = names(terms_of(S, mode))
            assert got == sorted(got, key=order.index), (S, mode)   # a sub-sequence of TERMS
            updates = [t.name for t in terms_of(S, mode) if t.updates_nodes]
            if mode == MOMENTS:
                assert updates == []        # the start's elastic moments: no node update
            else:
                assert updates == [got[-1]] == ["equivalent shear"], (S, mode)


def test_the_linear_operator_is_the_elastic_plates_whatever_the_physics():
    """OPERATOR (K w: the critical step's estimate, the statics) is the same three terms for every
    physics of a plate (two for a beam), and the start's elastic moments are its moment terms."""
    for S in PHYSICS:
        expect = ["bending joints"] + ([] if S.beam else ["twisting joints"])
        assert names(terms_of(S, OPERATOR)) == expect + ["equivalent shear"], S
        assert names(terms_of(S, MOMENTS)) == expect, S


def test_the_step_takes_the_terms_of_its_options_and_no_other():
    for S in PHYSICS:
        step = set(names(terms_of(S, STEP)))
        assert ("ball contact" in step) == S.ball
        assert ("membrane links" in step) == (S.von_karman and not S.von_mises)
        assert ("section points" in step) == ("section joints" in step) == S.sections
        assert ("bending joints" in step) == (not S.sections)   # the section points make the joints
        assert ("twisting joints" in step) == (not S.beam and not S.von_mises)
        assert ("link strains" in step) == S.resultant
        assert ("broken joints" in step) == S.breakable
        nonlocal_terms = ["joint strains", "strain smoothing", "nonlocal strain"]
        assert all((t in step) == S.fracture_length for t in nonlocal_terms), S
        if S.fracture_length:   # the averages a pass ahead of the joints that break on them
            got = names(terms_of(S, STEP))
            assert got.index("nonlocal strain") == got.index("bending joints") - 1
            assert [got.index(t) for t in nonlocal_terms] == sorted(got.index(t) for t in nonlocal_terms)
        assert names(terms_of(S, DIAGNOSE)) == names(terms_of(S, STEP))
        if S.resultant:   # the links' strains are computed a pass ahead of the joints that read them
            got = names(terms_of(S, STEP))
            assert got.index("link strains") < got.index("bending joints")


@pytest.fixture(scope="module")
def programs():
    """Programs of a spread of physics (allocated only: nothing is compiled)."""
    td.init()
    from taichi_dem.sim.program import Program

    made = []
    for S in PHYSICS[::7]:
        made.append(Program(S, (9, 1 if S.beam else 7), 2))
    yield made
    for p in made:
        p.destroy()


def test_a_program_allocates_exactly_the_fields_its_terms_declare(programs):
    import taichi as ti

    for prog in programs:
        declared = {f.name: f for f in fields_of(prog.physics)}
        node_shaped = {k for k, v in vars(prog).items() if isinstance(v, ti.Field) and not k.startswith("_")
                       and len(v.shape) >= 3 and tuple(v.shape[1:3]) == prog.box}
        assert node_shaped == set(declared), prog.physics
        for name, spec in declared.items():
            f = getattr(prog, name)
            assert (f.dtype == ti.i32) == (spec.dtype == "i32"), name
            assert (f.shape[3] if len(f.shape) == 4 else 1) == spec.width, name
        # a checkpoint holds the declared state, nothing else
        assert [n for n, _, _ in prog.state_channels()] == [f.name for f in fields_of(prog.physics) if f.state]


def test_an_option_a_scene_lacks_allocates_nothing():
    """The elastic small-mode plate has the motion, the joints' moments and nothing else."""
    S = Physics(beam=False, plastic=False, breakable=False, poisson=False, ball=False, load_slots=4, stepping="fused")
    assert {f.name for f in fields_of(S)} == {"w", "v", "force", "mx", "my", "mt"}
    beam = Physics(beam=True, plastic=False, breakable=False, poisson=False, ball=False, load_slots=4, stepping="fused")
    assert {f.name for f in fields_of(beam)} == {"w", "v", "force", "mx"}


def test_a_fresh_case_starts_from_its_terms_declared_values():
    """Plastic, breakable, element-failing plate with plastic twisting and a ball: after the reset
    (and before any step) every declared field holds its declared value: a number, or the case's
    own parameter (the backbone angles start at the first-yield angles)."""
    from taichi_dem.studies.scenes.ball_impact import table1_case

    ens = td.Ensemble([table1_case(250.0, shape=(9, 9), fracture_mode="element", twisting="plastic")])
    try:
        g, q = ens._where[0]
        prog, c = g.prog, g.slots[0]
        par = prog.par.to_numpy()[c]
        checked = 0
        for spec in fields_of(prog.physics):
            if spec.reset is None:
                continue
            a = prog.read(spec.name, c, (9, 9))
            want = par[COLUMN[spec.reset]] if isinstance(spec.reset, str) else spec.reset
            assert np.all(a == want), spec.name
            checked += 1
        assert checked >= 10
        assert {"thb_x", "thb_y", "thb_t", "intact_x", "intact_t", "failed"} <= {f.name for f in fields_of(prog.physics)}
    finally:
        ens.close()


def test_a_field_declared_by_two_terms_is_refused(monkeypatch):
    import taichi_dem.sim.terms as terms

    twice = Term("a second bending", "bending_joints", needs=lambda S: True,
                 fields=lambda S: [Field("mx")])
    monkeypatch.setattr(terms, "TERMS", terms.TERMS + (twice,))
    S = Physics(beam=True, plastic=False, breakable=False, poisson=False, ball=False, load_slots=0, stepping="fused")
    with pytest.raises(ValueError, match="field 'mx' declared by the terms 'bending joints' and 'a second bending'"):
        terms.fields_of(S)


def test_a_field_declaration_is_checked():
    with pytest.raises(ValueError, match="Field 'x': dtype must be 'real' or 'i32', got 'f16'"):
        Field("x", dtype="f16")
    with pytest.raises(ValueError, match="Field 'x': reset 'TH0Z' is not a parameter column"):
        Field("x", reset="TH0Z")
    with pytest.raises(ValueError, match="Field 'x': width must be >= 1, got 0"):
        Field("x", width=0)
    with pytest.raises(ValueError, match="mode must be one of STEP, DIAGNOSE, OPERATOR, MOMENTS"):
        TERMS[0].runs(PHYSICS[0], 7)


def test_every_term_is_a_function_of_the_program():
    from taichi_dem.sim.program import Program

    for t in TERMS:
        assert callable(getattr(Program, t.func, None)), t.func
        assert t.over in ("rows", "cells", CASE)
