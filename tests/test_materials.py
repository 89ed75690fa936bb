"""td.materials: the published material cards.

The expected values below are the publications' constants, typed here from the sources the cards
cite (not read from the cards), and every curve, rate factor and fracture strain is computed here
from them."""
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import taichi_dem as td
from taichi_dem.model import materials as M

ROOT = Path(__file__).resolve().parents[1]
MPa, GPa = 1e6, 1e9

# E, nu, rho, and the static curve sigma_0 + B eps_p^n (B = None: perfectly plastic), as published
PUBLISHED = {
    "aisi_304": dict(E=193 * GPa, nu=0.29, rho=8000.0, A=310 * MPa, B=1000 * MPa, n=0.65),
    "al_6061_t6": dict(E=68.9 * GPa, nu=0.33, rho=2700.0, A=324 * MPa, B=114 * MPa, n=0.42),
    "al_2024_t3": dict(E=73.1 * GPa, nu=0.33, rho=2780.0, A=369 * MPa, B=684 * MPa, n=0.73),
    "mild_steel": dict(E=210 * GPa, nu=0.3, rho=7850.0, A=250 * MPa, B=None, n=None),
    "weldox_460e": dict(E=200 * GPa, nu=0.33, rho=7850.0, A=490 * MPa, B=807 * MPa, n=0.73),
    "arai_2017": dict(E=71.6 * GPa, nu=0.0, rho=2700.0, A=505 * MPa, B=None, n=None),
}
# Johnson-Cook rate terms: C, r0 [1/s], form ("log": 1 + C ln(r/r0); "power": (1 + r/r0)^C, Borvik 2001)
JC_RATE = {
    "aisi_304": (0.07, 1.0, "log"),
    "al_6061_t6": (0.002, 1.0, "log"),
    "al_2024_t3": (0.0083, 1.0, "log"),
    "weldox_460e": (0.0114, 5e-4, "power"),
}


def jc_factor(rate, c, r0, form):
    return 1.0 + c * np.log(rate / r0) if form == "log" else (1.0 + rate / r0) ** c


def cs_factor(rate, d, q):
    return 1.0 + (rate / d) ** (1.0 / q)


def test_the_cards_are_the_six_named():
    assert set(td.materials.names()) == set(PUBLISHED)


@pytest.mark.parametrize("name", sorted(PUBLISHED))
def test_each_card_builds_a_material_with_its_published_constants_and_curve(name):
    p = PUBLISHED[name]
    c = td.materials.card(name)
    mat = c.material()
    assert isinstance(mat, td.Material) and mat.plastic
    assert (mat.young, mat.poisson, mat.density) == pytest.approx((p["E"], p["nu"], p["rho"]), rel=1e-12)
    for eps in (0.0, 0.1):
        expected = p["A"] if p["B"] is None else p["A"] + p["B"] * eps ** p["n"]
        assert mat.static_yield(eps) == pytest.approx(expected, rel=1e-12), (name, eps)
    assert (mat.hardening is None) == (p["B"] is None)
    assert c.source and c.title and c.name == name
    # the function's docstring cites a source with its year
    assert any(str(y) in getattr(M, name).__doc__ for y in range(1950, 2025)), name


@pytest.mark.parametrize("name", sorted(JC_RATE))
def test_the_cowper_symonds_fit_reproduces_the_johnson_cook_term_within_its_recorded_error(name):
    c_, r0, form = JC_RATE[name]
    card = td.materials.card(name)
    fit, rate = card.rate_fit, card.material().rate
    assert fit.rates == (1.0, 1.0e4) and (rate.D, rate.q) == (fit.D, fit.q)
    r = np.logspace(0.0, 4.0, 4001)          # a finer grid than the fit's
    target = jc_factor(r, c_, r0, form)
    err = np.abs(cs_factor(r, rate.D, rate.q) - target) / target
    assert err.max() <= fit.max_error * (1 + 1e-9)
    assert err.max() >= 0.999 * fit.max_error       # the recorded error is the fit's, not a loose bound
    # and the fit is a least-squares optimum of the relative error on its own rates
    rf = np.logspace(0.0, 4.0, fit.points)
    tf = jc_factor(rf, c_, r0, form)

    def sse(d, q):
        return float(np.sum(((cs_factor(rf, d, q) - tf) / tf) ** 2))

    best = sse(fit.D, fit.q)
    for d, q in ((fit.D * 1.01, fit.q), (fit.D / 1.01, fit.q), (fit.D, fit.q * 1.001), (fit.D, fit.q / 1.001)):
        assert sse(d, q) > best


def test_mild_steel_keeps_the_published_cowper_symonds_constants():
    card = td.materials.card("mild_steel")
    assert card.rate_fit is None
    assert (card.material().rate.D, card.material().rate.q) == (40.4, 5.0)    # Jones, Structural Impact
    assert td.materials.card("arai_2017").material().rate is None


def test_fracture_strains_follow_from_the_published_failure_data():
    def locus(d1, d2, d3, t):
        return d1 + d2 * math.exp(d3 * t)

    for name, d in (("al_2024_t3", (0.13, 0.13, -1.5)), ("weldox_460e", (0.0705, 1.732, -0.54))):
        v = td.materials.card(name).fracture_plastic_strain
        assert (v.low, v.nominal, v.high) == pytest.approx(
            (locus(*d, 2 / 3), locus(*d, 1 / math.sqrt(3)), locus(*d, 1 / 3)), rel=1e-12)
        assert td.materials.card(name).material().fracture_plastic_strain == pytest.approx(v.nominal, rel=1e-15)
    for name, (e_nom, e_lo, e_hi) in (("aisi_304", (0.70, 0.40, 0.70)), ("al_6061_t6", (0.12, 0.12, 0.17)),
                                      ("mild_steel", (0.20, 0.20, 0.23))):
        v = td.materials.card(name).fracture_plastic_strain
        assert (v.low, v.nominal, v.high) == pytest.approx(
            (math.log(1 + e_lo), math.log(1 + e_nom), math.log(1 + e_hi)), rel=1e-12)
    arai = td.materials.card("arai_2017")
    assert arai.material().fracture_strain == 0.09 and arai.material().fracture_plastic_strain is None
    assert arai.material(fracture="plastic_strain").fracture_plastic_strain == pytest.approx(0.09 - 505e6 / 71.6e9)
    assert not td.materials.card("aisi_304").material(fracture=None).breakable


def test_the_arai_card_is_the_table1_scenes_material():
    from taichi_dem.studies.scenes.ball_impact import table1_case

    scene = table1_case().plate.material
    assert td.materials.card("arai_2017").material() == scene


@pytest.mark.parametrize("name", sorted(PUBLISHED))
def test_spreads_are_ordered_and_the_variants_take_their_ends(name):
    card = td.materials.card(name)
    low, nominal, high = (card.material(variant=v) for v in ("low", "nominal", "high"))
    fields = {"young": "young", "poisson": "poisson", "density": "density", "yield_stress": "yield_stress",
              "fracture_plastic_strain": "fracture_plastic_strain"}
    for q, (lo, nom, hi) in card.spread.items():
        assert lo <= nom <= hi and lo < hi, (name, q)
        if q in fields:
            assert (getattr(low, fields[q]), getattr(nominal, fields[q]), getattr(high, fields[q])) == (lo, nom, hi)
    if name != "arai_2017":      # the paper gives one value each
        assert "yield_stress" in card.spread
    else:
        assert card.spread == {}


def test_a_value_with_its_ends_out_of_order_is_refused():
    with pytest.raises(ValueError, match=r"low <= nominal <= high.*low=2\.0.*nominal=1\.0"):
        M.Value(1.0, 2.0, 3.0)


def test_bad_input_names_the_parameter_the_value_and_what_is_allowed():
    with pytest.raises(ValueError) as e:
        td.materials.card("aisi304")
    assert all(s in str(e.value) for s in ("name", "'aisi304'", "'aisi_304'", "'weldox_460e'"))
    card = td.materials.card("aisi_304")
    with pytest.raises(ValueError) as e:
        card.material(variant="mid")
    assert all(s in str(e.value) for s in ("variant", "'mid'", "'low'", "'nominal'", "'high'"))
    with pytest.raises(ValueError) as e:
        card.material(fracture="surface_strain")       # no bending surface strain is published for 304
    assert all(s in str(e.value) for s in ("fracture", "'surface_strain'", "'plastic_strain'", "None"))
    with pytest.raises(ValueError) as e:
        card.material(yield_criterion="tresca")         # the Material's own check
    assert all(s in str(e.value) for s in ("yield_criterion", "'tresca'", "von_mises"))


def test_importing_the_package_computes_no_fit_and_starts_no_taichi():
    code = ("import taichi_dem as td\n"
            "assert td.materials.fit_cowper_symonds.cache_info().currsize == 0\n"
            "import taichi.lang.impl as impl\n"
            "assert impl.get_runtime().prog is None, 'Taichi was initialised on import'\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                          cwd=ROOT, env={**__import__("os").environ, "PYTHONPATH": str(ROOT)})
    assert proc.returncode == 0, proc.stderr[-2000:]


def test_the_docs_page_shows_the_cards_table():
    page = (ROOT / "docs" / "materials.md").read_text(encoding="utf-8")
    assert td.materials.table() in page


def test_the_overrides_reach_the_material():
    card = td.materials.card("al_6061_t6")
    mat = card.material(poisson=0.0, rate=False, yield_criterion="uniaxial", fracture=None)
    assert (mat.poisson, mat.rate, mat.yield_criterion, mat.breakable) == (0.0, None, "uniaxial", False)
    assert mat.hardening == td.PowerHardening(coefficient=114e6, exponent=0.42)
    with pytest.raises(ValueError, match=r"yield_criterion='uniaxial' with poisson=0\.33"):
        card.material(yield_criterion="uniaxial")        # the Material refuses uniaxial fibres with nu


def test_the_materials_page_s_fit_readings_are_the_cards():
    """docs/materials.md's readings of the rate fits, in its prose: 401 log-spaced rates from 1 to
    1e4 /s; the largest error at 1 /s for every card; for 304 off by 10 % at 1 /s and by 6 % at
    1e4 /s (1.74 against 1.64); the weak terms (the aluminium alloys, Weldox 460 E) 0.3-1.3 %, their
    D 1e9-1e12 /s; the Arai card's eps_f = eps_d - sigma_0 / E = 0.083."""
    assert (M.FIT_POINTS, M.FIT_RATES) == (401, (1.0, 1.0e4))
    fits = {n: td.materials.card(n).rate_fit for n in td.materials.names()}
    fits = {n: f for n, f in fits.items() if f is not None}
    assert all(f.worst_rate == 1.0 for f in fits.values()), fits
    steel = td.materials.card("aisi_304")
    jc, cs = steel.johnson_cook_rate.factor(1e4), 1 + (1e4 / fits["aisi_304"].D) ** (1 / fits["aisi_304"].q)
    assert (round(100 * fits["aisi_304"].max_error), round(100 * (cs / jc - 1)), round(cs, 2), round(float(jc), 2)) \
        == (10, 6, 1.74, 1.64)
    weak = [fits[n] for n in ("al_6061_t6", "al_2024_t3", "weldox_460e")]
    assert (round(100 * min(f.max_error for f in weak), 1), round(100 * max(f.max_error for f in weak), 1)) == (0.3, 1.3)
    assert all(1e9 <= f.D < 1e13 for f in weak)
    arai = td.materials.card("arai_2017")
    assert round(arai.fracture_plastic_strain.nominal, 3) == 0.083 == round(0.09 - 505e6 / 71.6e9, 3)


def _row(page, name):
    rows = [line for line in page.splitlines() if line.startswith(f"| `{name}` |") and line.count("|") == 4]
    assert len(rows) == 1, name
    return rows[0]


def test_the_materials_page_s_sources_table_states_the_cards_inputs():
    """The sources table of docs/materials.md types the published constants of each card (the
    page-number check lets it, as the cards' inputs): they are the card's values."""
    page = (ROOT / "docs" / "materials.md").read_text(encoding="utf-8")
    g = lambda v: f"{v:g}"
    mpa = lambda v: f"{v / 1e6:g} MPa"
    want = {}
    for name in td.materials.names():
        c = td.materials.card(name)
        texts = []
        if c.johnson_cook_rate is not None and c.hardening_coefficient is not None and name == "aisi_304":
            texts += [f"$A$ = {mpa(c.yield_stress.nominal)}", f"$B$ = {mpa(c.hardening_coefficient.nominal)}",
                      f"$n$ = {g(c.hardening_exponent.nominal)}", f"$C$ = {g(c.johnson_cook_rate.C)}",
                      f"$r_0$ = {g(c.johnson_cook_rate.reference_rate)} /s", f"yield {mpa(c.yield_stress.low)}",
                      f"elongation {round(100 * c.elongation.low)} %"]
        if c.johnson_cook_fracture is not None:
            f = c.johnson_cook_fracture
            texts.append(", ".join(f"$D_{k}$ = {g(getattr(f, f'D{k}'))}" for k in range(1, 6)))
        if name in ("al_6061_t6", "al_2024_t3"):
            texts.append(f"yield stress {mpa(c.yield_stress.low)}")
        if name == "al_6061_t6":
            texts.append(f"elongation {round(100 * c.elongation.low)} % (sheet) to {round(100 * c.elongation.high)} % (bar)")
        if name == "mild_steel":
            texts += [f"$D$ = {g(c.cowper_symonds[0])} /s, $q$ = {g(c.cowper_symonds[1])}",
                      f"A36 {mpa(c.yield_stress.nominal)}", f"S{round(c.yield_stress.low / 1e6)} to "
                      f"S{round(c.yield_stress.high / 1e6)}",
                      f"elongation {round(100 * c.elongation.low)}-{round(100 * c.elongation.high)} %"]
        if name == "weldox_460e":
            texts += [f"$r_0$ = {c.johnson_cook_rate.reference_rate:.0e}".replace("e-04", "e-4") + " /s",
                      f"minimum, {mpa(c.yield_stress.low)}"]
        if name == "arai_2017":
            texts.append(f"({g(c.density.nominal)} kg/m³)")
        thermal = c.not_modelled.get("thermal softening", "")
        if "(m = " in thermal:                                   # the thermal exponent the card records
            texts.append("$m$ = " + thermal.split("(m = ")[1].rstrip(")"))
        want[name] = texts
    for name, texts in want.items():
        row = _row(page, name)
        missing = [t for t in texts if t not in row]
        assert not missing, (name, missing)
    assert sum(map(len, want.values())) >= 20
