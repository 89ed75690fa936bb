r"""The pages' prose types no measured number: on the pages of ``ALLOWED`` (the study pages, the
theory, ParaView, stability and ballistic-limit pages, the README, ...) every number outside their
data blocks (which tests/test_study_tables.py holds to the studies' JSON), outside the texts the
code generates for them and a named test holds there (``HELD``, e.g. the material cards' table),
and outside code, is a grid's size (a label of the study's data, e.g. "41 points", "21 x 21"), one
of the page's flag ``VALUES``, or a phrase of the allow-list below, each with the reason it is
typed: a model input, a name, an equation number, a setting the page tells the reader to use,
arithmetic of stated inputs (checked here), a number a named test of the suite asserts (the reason
names the test and its bound, about 3x the reading), or a number the page itself says is history
or from a log that the committed data does not keep. Anything else fails, so a reading typed into
the prose instead of being generated from the JSON (scenarios/study_pages.py --write) is found.

$...$ math is read too, for the numbers that have the form of a reading (``READING``: a mantissa
times a power of ten, a percentage, a decimal); its integers, fractions and exponents (the 2 of
$2/\omega$, the 12 of $E h^3/12$, $10^{-7}$) are the equations' constants and inputs, and a decimal
constant or input ($1.5 M_0$, $\nu = 0.3$) is allow-listed with its reason like a phrase of the prose.

Not covered: docs/changelog.md, which is history by nature (each entry the numbers of its day); an
integer reading inside math ($w_c/h = 2$ reads as a constant); and the pages listed in
``NOT_CHECKED`` (each with why; a new page that types numbers must join one of the two)."""
import json
import math
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT / "outputs" / "reference"

# page -> {phrase typed in its prose: why it may be typed}. A phrase is removed (whole: not followed
# by more digits) before the page's numbers are read; every phrase must still be on its page.
ALLOWED = {
    "docs/studies/material_laws.md": {
        # names and model inputs
        "Table 1": "the paper's table of inputs (plate, ball, alloy): a name",
        "nu = 0": "Poisson's ratio of a law (scenarios/material_laws.py's LAWS): an input",
        # the labelled historical note: measured on code before a joint broke as a whole, not rerun
        # (the JSON of that version is only in the repository's history)
        "230.6 / 202.2 m/s": "historical note: the Table 1 alloy on 21 / 41 points, earlier code",
        "244.1 / 208.2": "historical note: hardening, earlier code",
        "325.0": "historical note: the aluminium rate law on 21 points, earlier code",
        "undecided at 6 ms": "historical note: the cap of that search (10 t_end), earlier code",
        "a 298 s search": "historical note: that search's wall time, earlier code",
        "152.7 / 133.2": "historical note: mild steel, earlier code",
        "a run at 267 m/s went unstable at 1.7 ms": "historical note: the steel rate-law search's stop, earlier code",
        "gave 141 m/s": "historical note: a fracture measure tried on earlier code and not kept (no data)",
    },
    "docs/studies/fracture_rules.md": {
        "eq. 12": "the paper's equation number of the joint law",
        # the strip paragraph: what was looked at by hand in one run, and the step's slope bound
        "tens of degrees beyond 45": "45 degrees is the slope 1 that the step's estimate covers: geometry",
        "(slopes up to 1)": "the slope bound built into the critical-step estimate: a model constant",
        "unstable at 0.83 ms": "seen by hand in that run at the default step; the JSON keeps only its rerun",
        # the 161-point search's log, a paragraph that says the committed JSON does not keep these
        "at 184.9-198.4 m/s": "log: the bracket of the earlier, unfinished 161-point search",
        "at 180.0, 183.4 and 186.9 m/s": "log: the first batch's stopped runs",
        "through at 190.3 m/s": "log: the first batch's lowest perforation",
        "(residual 26-48 m/s)": "log: the first batch's residual speeds",
        "decided at 1.46 ms": "log: when the lowest perforation was decided",
        "closed to 3e-4": "log: that run's energy ledger",
        "after 1.2 ms": "log: when the four runs went unstable",
        "189.1 m/s had \"perforated\" at 1.42 ms": "log: an earlier invocation's reading of one run",
        "off by 0.496": "log: that run's energy ledger",
        "at 2.4 ms of simulated time after 21 min": "log: an earlier attempt's progress",
        "about 1.5 h": "log: the wall time of the search's three invocations",
    },
    "docs/studies/large_deflection.md": {
        "Table 1": "the paper's table of inputs: a name",
        "at 200 m/s": "the impact part's ball speed (scenarios/large_deflection_study.py): an input",
        "At 160 us": "the time of the snapshot the JSON keeps (yielded_160us): a label of the data",
        "at 320 us": "the impact part's end time: an input",
        "+-1 m/s": "the bisection's tolerance: an input",
        "on 21 and 41 points": "the limits part's grids, with their time step: labels of the data",
        "s on 81)": "the limits part's finest grid, with its time step: a label of the data",
        r"4 \times 10^{-8}": "the limits part's time step on 81 points (scenarios/large_deflection_study.py): an input",
        "229.6 / 201.0 / 203.1 m/s": "historical note (labelled: before a cracked joint broke as a whole)",
        "to 0.5 % in peak deflection": "tests/test_von_mises_plate.py asserts the peak deflections within 5e-3",
        "0.75 % → 0.16 % from 11 to 21 points": "tests/test_von_mises_plate.py asserts the gaps < 9e-3 and < 2e-3 "
                                               "(and a fall by 0.35x at least) on 11 x 11 and 21 x 21",
    },
    "docs/theory/large_deflections.md": {
        # model inputs, names, equation numbers, test set-ups
        "for up to 0.49": "the largest Poisson's ratio tests/test_von_karman_static.py runs (parametrised): an input",
        "at t = 0": "a time: the start",
        "over 8000 steps": "the run length of the ledger test: an input",
        "over 40 000 steps": "the run length of the drift test: an input",
        "(41 points, h/L = 0.02)": "the tests' beam: inputs",
        "safety 0.9": "the automatic step's safety factor: a model constant",
        "up to about 0.45": "derived from the safety: 1/0.81 = 1 + w_x^2 + eps covers |w_x| up to about 0.45-0.48",
        "multiplied by 2.1 (slopes up to 1": "the impact margin of the critical-step estimate: a model constant",
        "step is 0.62 of": "0.9 / sqrt(2.1), the two constants before it (checked below)",
        "rtol = 1e-10": "the static solve's default tolerance: an input",
        "default 100": "the static solve's default iteration cap: an input",
        "are 0)": "identically zero on a beam: not a reading",
        "(0 where there is none": "zero by definition where there is no joint",
        "16 elastic-perfectly plastic fibres": "the section's fibre count: a model constant",
        "at 16 fibres": "the section's fibre count: a model constant",
        "Poisson's ratio 0": "the resultant links' only ratio: a model restriction",
        "(41 x 3,": "a test's grid: a label",
        "and (41)": "the beam test's finer grid: a label",
        "At and 0.02": "the second small amplitude w/h of tests/test_von_karman_static.py: an input",
        "at 1, at 2": "amplitudes A/h of tests/test_von_karman.py: inputs",
        "over 12 periods": "the A/h = 3 run's length: an input",
        "aluminium 6061-T6": "an alloy's name",
        "64-bit": "a word size: a name",
        "impact at 800 m/s": "the stability test's ball speed: an input",
        "(0.9 critical_dt,": "the automatic step's safety factor: a model constant",
        "eq. 12": "the paper's equation number",
        "eq. 14": "the paper's equation number",
        "eqs. 8-12": "the paper's equation numbers",
        "Table 1": "the paper's table of inputs: a name",
        # arithmetic of the stated inputs (checked by test_the_theory_page_s_derived_numbers_hold)
        "within 0.1 %, 1/2.2": "dt_crit = dx / c / sin(39 pi / 80) on 41 points (0.08 % above dx / c; the closed "
                               "form tests/test_von_karman.py::test_critical_step_covers_the_axial_waves asserts to "
                               "1e-6), and the bending / axial step ratio it asserts to 2.2 +- 3 %",
        "doubles at 40 /s and is 2.9 times the static one at 1000 /s": "Cowper-Symonds with D = 40.4 /s, q = 5",
        "15 % for the steel": "x_r of the speed page's steel (scenarios/material_cost.py: 310 MPa, 200 GPa, D = 100 /s, q = 10, 0.33 us)",
        "0.6 % for an aluminium alloy": "x_r of the Table 1 alloy (505 MPa, 70 GPa, D = 6500 /s, q = 4, 0.1 us)",
        # numbers a test asserts (the test, and its bound)
        "about 1.9": "Ritz's w_c/h of the sliding plate, which "
                     "tests/test_von_karman_static.py::test_simply_supported_sliding_plate_under_pressure_converges_to_ritz "
                     "asserts within 0.05 of 1.9",
        "the 0.15 % by which": "the same test asserts the sliding plate stiffer by 0.05-0.45 %",
        "stiffer to 1.2 %": "the same test asserts the DEM's difference to Ritz's within 2 %",
        "Newton takes 5 iterations on the plate": "tests/test_von_karman_static.py asserts <= 6",
        "8-9 on the beam": "tests/test_von_karman_static.py asserts <= 10",
        "(required: 0.5 %)": "tests/test_von_karman.py's bound itself",
        "beats by up to 3 %": "tests/test_von_karman.py (A/h = 3) asserts the amplitude within 5 %",
        "0.14 % off over four periods and 0.64 % over twelve": "the same test asserts < 0.3 % and < 0.8 %",
        "to 0.57 % of": "tests/test_section.py asserts < 0.7 %",
        "within 0.2 %": "tests/test_section.py asserts M/Mp + (N/Np)^2 = 1 within 3e-3",
        "within 1 % of": "tests/test_hardening.py asserts the bilinear section's moment to 1 % of M0",
        "within 2 and of them": "tests/test_hardening.py asserts the series log and exp within 2 and |t| + 2 units",
        "6.9 → 6.2 → 5.5 mm": "tests/test_hardening.py asserts these peaks to 0.1 mm",
        "residual speed 581 m/s": "tests/test_von_karman_sections.py asserts 581.4 +- 4 m/s (the page's 577-585)",
        "(tested: 577-585 m/s,": "that test's bound itself",
        # readings in its $...$ math, each asserted by the test named (the bound about 3x the reading)
        r"\nu = 0.3": "the Poisson's ratio of tests/test_von_karman_static.py's plane-stress plate: an input",
        "w_c/h = 1.84": "test_a_plane_stress_plate_with_poisson_converges_to_ritz asserts Ritz's 1.838 +- 1e-3",
        r"8.8 \times 10^{-4}": "the same test asserts the 21 x 21 error < 1e-3",
        r"7 \times 10^{-4}": "the held and sliding plate tests assert the 21 x 21 errors < 8e-4",
        r"4 \times 10^{-7}": "tests/test_von_karman.py::test_ledger_closes_in_elastic_von_karman_runs asserts < 1e-6",
        r"1.5 \times 10^{-6}": "tests/test_von_karman.py::test_hinged_beam_is_duffing asserts the A/h = 1 ledger < 5e-6",
        "A/h = 1": "an amplitude of that test: an input",
        "1/0.81 = 1.23": "arithmetic of the safety 0.9 (checked below)",
        "|w_x| < 0.45": "derived from the safety (see 'up to about 0.45')",
        "w/h = 1.5": "test_clamped_held_beam_under_a_point_load_converges_to_the_continuum asserts 1.3 < w/h < 1.8",
        r"+1.45 \times 10^{-2}": "the same test asserts the 41-point error < 4.5e-3 and the 21/41 ratio < 4.4 (so < 2e-2)",
        r"+3.75 \times 10^{-3}": "the same test asserts < 4.5e-3",
        r"+7.4 \times 10^{-3}": "the same test asserts the 41-point axial error < 2.5e-3 and the ratio < 4.4 (so < 1.1e-2)",
        r"+1.8 \times 10^{-3}": "the same test asserts < 2.5e-3",
        r"2 \times 10^{-5}": "test_simply_supported_held_plate_under_pressure_converges_to_ritz asserts Ritz's "
                             "truncation (13 against 21 terms) and Richardson's extrapolation (Q = 3000) < 5e-5",
        "w_c/h = 1.94": "the same test asserts Ritz's 1.937 +- 1e-3",
        r"-2.6 \times 10^{-3}": "the same test asserts the 21 x 21 error < 8e-4 and the 11/21 ratio < 4.5 (so < 3.6e-3)",
        r"-6.6 \times 10^{-4}": "the same test asserts < 8e-4",
        "w_c/h = 0.95": "the same test asserts Ritz's 0.946 +- 1e-3",
        r"-2.2 \times 10^{-3}": "the same test (Q = 500): < 8e-4 on 21 x 21 and the ratio < 4.5 (so < 3.6e-3)",
        r"-5.5 \times 10^{-4}": "the same test (Q = 500) asserts < 8e-4",
        r"7 \times 10^{-6}": "the same test asserts Richardson's extrapolation at Q = 500 < 2e-5",
        "w/h = 0.01": "the first small load of test_small_loads_give_the_linear_solution: an input",
        r"9 \times 10^{-5}": "that test asserts the difference < (w/h)^2 = 1e-4",
        r"3.7 \times 10^{-4}": "that test asserts the second difference 4x the first (+- 2 %)",
        r"+1.5 \times 10^{-5}": "tests/test_von_karman.py's PERIOD_ERROR asserts < 5e-5 at A/h = 0.5",
        "A/h = 0.5": "an amplitude of that test: an input",
        r"+5.9 \times 10^{-5}": "PERIOD_ERROR asserts < 2e-4 at A/h = 1",
        r"+2.3 \times 10^{-4}": "PERIOD_ERROR asserts < 7e-4 at A/h = 2",
        "A/h = 0.01": "the small amplitude of test_small_amplitude_period_is_the_linear_one: an input",
        r"1.002 \times 1.5 M_0": "tests/test_section.py asserts the fully plastic moment to 0.3 % (1.5 M_0: the "
                                 "rectangle's shape factor, a constant)",
        r"9 \times 10^{-9}": "tests/test_section.py asserts the cyclic path's closure < 2e-8",
        "-1.5 M_0": "the rectangle's fully plastic moment: a constant",
        "2.96 M_0": "tests/test_section.py asserts 2 M_bb = 2 x 1.5 M0 (1 - (1/5)^2 / 3) to 1e-9: eq. 12's arithmetic",
        "n = 0.42": "the 6061-T6 card's hardening exponent: an input",
        "D = 40.4": "mild steel's Cowper-Symonds D: an input",
        r"\Delta t = 0.33": "the speed page's steel step: an input",
        r"\Delta t = 0.1": "the Table 1 alloy's step: an input",
        r"3.4 \times 10^{-6}": "tests/test_hardening.py asserts the ledgers < 5e-6",
        r"1.7 \times 10^{-6}": "the same assertion",
        r"5 \times 10^{-6}": "that bound itself",
        r"8 \times 10^{-15}": "tests/test_hardening.py's bound on the series' relative error itself",
        r"5.7 \times 10^{-7}": "tests/test_von_karman_sections.py::test_table1_impact_at_800_m_s_is_stable_on_the_"
                               "automatic_step asserts the step to its closed form (1e-6) and that form to 5.7e-7",
        r"2.4 \times 10^{-3}": "the same test asserts the ledger < 3e-3",
        r"3 \times 10^{-3}": "that bound itself",
        r"\sigma_0 / E = 0.7": "505 MPa / 71.6 GPa, Table 1's inputs (checked below)",
        # the compile-cost paragraph: labelled history of how the kernels were restructured (no data kept)
        "over ten minutes on a 7 x 7 grid": "history: a setting tried and not used",
        "took 49 s to compile": "history: the operator kernel before the row was bound to a local",
        "first, 3 s)": "history: after that change",
        "took 1.7-2x as long": "history: a second copy of the stages, not kept",
        "made it 2x slower again": "history: a third copy, not kept",
        "10-20 % shorter": "history: the first results after the start kernel was removed",
    },
    "docs/paraview.md": {
        # times and settings of the scenes and of render_paraview.py: inputs
        "0.00016 is 160 us": "the picture's time, as the time field shows it: an input of the rendering",
        "at 160 us": "the picture's time: an input",
        "t = 160 us": "the picture's time: an input",
        "At 160 us": "the picture's time: an input",
        "default 160e-6": "render_paraview.py's default time: an input",
        "101 frames, every 4 us over 400 us": "ball_impact's defaults, frames = 100 over t_end = 400e-6 (checked below)",
        "K + 1": "the frame count of frames = K: a formula",
        "(ny-1)": "the cell index formula",
        "y = ly/2": "the beam's line: a formula",
        "Fig. 10": "the paper's figure number",
        "eq. 14": "the paper's equation number",
        "Table 1": "the paper's table of inputs: a name",
        # the viewer's settings this page recommends: inputs a reader types into ParaView
        "range 1e-4 to 0.3 rad": "a colour map range to set",
        "the floor 1e-5": "a colour map floor to set",
        "14 table values": "a colour map setting",
        "between 0.5 and 2": "a threshold to set",
        "between 0 and 0.5": "a threshold to set",
        "( 0.5 to 1,": "a threshold to set",
        "(1, 1, k)": "a scale vector to set",
        "(0, 0, 1)": "a normal to set",
        "k - 1": "the scale factor formula",
        "(k = 10 helps)": "a scale to set",
        "(k = 1e4 to 1e5)": "a scale to set",
        # the scenes' sizes and loads: inputs
        "on a 120 mm plate": "the Table 1 plate's size: an input",
        "the 1 m beam": "the cantilever scene's length: an input",
        "a 1 m plate": "the plate scene's size: an input",
        "its 1 N load": "the plate scene's load: an input",
        "ParaView 5.11": "a program's version: a name",
        # Table 1's inputs in its math, and their arithmetic (checked below)
        "E = 71.6": "Table 1's Young's modulus: an input",
        r"\varepsilon_d = 0.09": "Table 1's fracture strain: an input",
        r"\Delta x / D = 0.014": "theta_0 = M_0 dx / D = 2 sigma_0 dx / (E h) of Table 1's inputs (checked below)",
        r"\pm\theta_0 = 0.014": "the same arithmetic",
        r"\theta_d = 0.18": "theta_d = 2 eps_d dx / h of Table 1's inputs (checked below)",
        "[-0.18, 0.18]": "the same arithmetic",
    },
    "docs/stability.md": {
        "the automatic step is 0.9 of it": "the automatic step's safety factor: a model constant",
        "Table 1": "the paper's table of inputs: a name",
        # read from the page and asserted exactly by the tests named on it
        "at 2 and 5 x its critical step": "the two steps of tests/test_interrupted_run.py's shattering test: inputs",
        "run to 200 us": "that test's run length: an input",
        "breaks 618 and 718 joints": "tests/test_interrupted_run.py (the shattering test) reads these from the page "
                                     "and asserts them exactly",
        "off by up to 35 % and 24 % of its energy": "the same test, exactly (to the percent)",
        "off by more than 10 % of": "ensemble.RUNAWAY_ERROR, which the same test asserts equal to it",
        "stop within 5 steps": "the same test asserts the stop at step <= 5",
        "lower by 2.1 % and 5.2 %": "tests/test_impact.py::test_the_table1_impact_keeps_its_outcome_at_the_automatic_"
                                    "step reads them from the page and asserts them to 0.1 %",
        "(0.9 critical,": "the automatic step's safety factor: a model constant",
        "at 200 and 400 m/s (to 400 us)": "that test's speeds and run length: inputs",
        "(1e-7 s)": "Table 1's time step: an input",
        "3 x 3 clamped plate (one free node, 3.5 steps per period) ratchets at 0.9, dissipating 19 times the "
        "converged plastic work in 200 steps":
            "tests/test_properties.py::test_the_stability_page_states_how_far_the_single_node_plate_ratchets reads "
            "3.5 and 19 from the page and asserts them (to 0.1 and to the integer); 3 x 3, 0.9, 200: its inputs",
        "safety = 0.3": "the remedy's safety factor: an input (tests/test_properties.py)",
        "slopes up to 1 (its": "the impact margin's slope bound: a model constant",
        "times 2.1,": "ensemble.VK_IMPACT_STIFFENING, which tests/test_von_karman_sections.py reads from the page",
        "the default 0.9 is 0.62 of the step at rest. On 21 x 21 at 231 m/s, to 600 us, the largest ledger error is "
        "0.46 % at 0.9 of the step at rest, 0.25 % at 0.7, 0.23 % at the default 0.62, 0.13 % at 0.5 and 0.044 % at "
        "0.3, every run perforating with the same 34 broken joints and a plastic work of 164-174 J":
            "tests/test_von_karman_sections.py::test_the_impact_with_membrane_action_against_the_step_at_rest reads "
            "these from the page and asserts each to its digits (0.9 ... 0.3, 21 x 21, 231 m/s, 600 us: its inputs)",
        "(residual speed 51 m/s)": "tests/test_von_karman_sections.py asserts 46-56 m/s for that steel run",
        "(tested to 1 ms,": "that test's run length: an input",
        # the labelled history of the punched-out plugs (before a cracked joint broke as a whole; not rerun)
        "A run on 61 x 61 at 198 m/s once ran away": "history: a run on code before the fix",
        "at 846 us": "history: when it ran away",
        "at 267 m/s at 1.7 ms": "history: the steel run's stop on that code",
        "at slopes of 3-4": "history: what was seen in that run",
        "(the ledger's error, 0.5, is": "history: that run's ledger",
        "the slopes up to 1 that the step covers": "the impact margin's slope bound: a model constant",
        "period-2-step oscillation": "the oscillation's name (it alternates every step)",
        "searches on 61 x 61": "a grid: a label",
        "(a first-order gain of 4 % here, which this design removed)": "history: the naive release, not kept",
        "a V50 set of 40": "the V50 set's size: an input",
        r"5 \times 10^{-3}": "test_the_studies_runs_close_their_ledgers_as_the_stability_page_says (below) asserts "
                             "the stored studies' largest |energy_error| within 5e-3 and above a third of it",
        r"8 \times 10^{-7}": "tests/test_impact.py::test_the_table1_impact_keeps_its_outcome_at_the_automatic_step "
                             "asserts the automatic step is 8e-7 s (to one digit)",
        r"\le 0.3": "the remedy's safety factor (tests/test_properties.py): an input",
    },
    "docs/studies/time_step_and_grid.md": {
        "Table 1": "the paper's table of inputs: a name",
        "at 200 and 400 m/s": "the study's two ball speeds (scenarios/impact_convergence.py): inputs",
    },
    "docs/speed.md": {
        "a shared 2-core VM": "the machine: a name",
        "Taichi 1.7.4": "a program's version: a name",
        "Taichi 1.7": "a program's version: a name",
        "Table 1": "the paper's table of inputs: a name",
        "At 21 x 21 a run of the user's path is 20 000 steps of 441 nodes with 1001 samples":
            "the benchmark's user-path scene (scenarios/benchmark.py): inputs (441 = 21 x 21)",
        "11 to 161 points a side": "the accuracy study's grids: labels",
        "at 200 samples": "the diagnostics' sample count: an input",
        "(a few minutes on 2 cores)": "the machine: a name",
        # the scripts' inputs (scenarios/membrane_rate.py: SPEED, WINDOW, MIN_UPDATES; membrane_cost.py:
        # WINDOW; material_cost.py: the scene, --window, the first launch; sweep_benchmark.py: --quick, T_END)
        "at 250 m/s, the first 60 us after the kernels are loaded, at least 10 million node-updates":
            "membrane_rate.py's SPEED, WINDOW, MIN_UPDATES: inputs",
        "through 10 us windows so that": "membrane_cost.py's WINDOW: an input",
        "which times 10 million node-updates or more": "membrane_rate.py's MIN_UPDATES: an input",
        "sum their 16 fibres)": "the section's fibre count: a model constant",
        "a clamped steel plate 100 x 100 mm, 0.71 mm thick": "material_cost.py's scene: inputs",
        "= 200 GPa,": "material_cost.py's STEEL: an input",
        "= 310 MPa), struck at its centre by a 12.7 mm ball of 8.3 g at 200 m/s": "material_cost.py's scene: inputs",
        "the first 30 us of the impact after a first launch of 3 steps": "material_cost.py's --window and first "
                                                                         "launch: inputs",
        "(one round, 31 x 31, earlier the same day)": "the quiet run's settings: inputs and a label",
        "(range reduction, 12 terms of a log series and 20 of an exp series)": "section.pow64's series lengths: "
                                                                               "constants of the code",
        "a 9 x 9 plate,": "sweep_benchmark.py's --quick: an input",
        "t_end 800 us,": "sweep_benchmark.py's T_END: an input",
        # the labelled notes of hand measurements (the page says each was measured once and not kept)
        "What the last change did (2-5 % in turns,": "history: a note of that change's timing",
        "step 16-33 % faster before it": "history: a note of the change before",
        "15 % slower on 21 x 21, no faster on 161 x 161": "history: a tried layout, not kept",
        "did more work: 10-40 % slower": "history: a tried variant, not kept",
        "the strain pass: 5 % slower": "history: a tried variant, not kept",
        "(not physics, a measurement: 161 x 161, one case) puts the membrane links at about 2.2 ns and the shear "
        "cells at 1.7 ns of the 18.6 ns a node-step costs, the strain pass at 1.0 and the twist cells at 2.2":
            "history: a note of a hand measurement, not kept",
        "(Taichi's kernel profiler, 161 x 161, one thread, per-step launches, ms per step, each the fastest of 400 "
        "steps, an earlier run): the bending joints 0.36 (0.31 in small mode": "history: an earlier profile, not kept",
        "cells 0.37, the node update 0.21 (0.09 in small mode": "history: the same profile",
        "the twist cells 0.11, the links' strains 0.06.": "history: the same profile",
        "unrolling the 16 fibres of perfect plasticity at compile time (8 % faster on 81 x 81, measured once":
            "history: tried by hand and not kept (the page says so)",
        "40 % longer, 84 -> 118 s,": "history: tried by hand and not kept",
        "over the same 30 us on 31 x 31 points": "the counting build's run: inputs",
        "about 8 % of the point updates take the fibres' way (5 % with von Mises points;": "history: the counting "
                                                                                           "build's note, not kept",
        "elastic range, under 1 %), with 8 to 14 of their 16 fibres flowing": "history: the same note",
        "| power hardening | 3.11 | 2.16 |": "history: the counting build's table, not kept",
        "| + Cowper-Symonds | 6.40 | 4.15 |": "history: the same table",
        "| von Mises points | 3.91 | 3.23 |": "history: the same table",
        "| von Mises + hardening | 3.95 | 3.77* |": "history: the same table",
        "| von Mises + hardening + rate + fracture | 20.48 | 5.73* |": "history: the same table",
        "infinite slope at 0 |": "the equation's point: a constant",
        "(which took the rows above it down by 0.4-0.5 each)": "history: the same note",
    },
    "docs/guides/ballistic_limit.md": {
        "from 50 to 800 m/s": "the sweep's speeds: inputs",
        "(0 when it is stopped)": "zero by definition",
        "narrow each to 2 m/s": "the bisection's width, 2 x --tol 1: an input",
    },
    "docs/materials.md": {
        # names of the cards' metals
        "(2024-T3, Weldox 460 E)": "alloys' names",
        "(304, 6061-T6, mild steel;": "alloys' names",
        "for Weldox 460 E, and": "an alloy's name",
        "strong term (304,": "an alloy's name",
        "C = 0.07": "304's Johnson-Cook C: an input",
        "**304's strain-induced": "an alloy's name",
        r"\varepsilon_d = 0.09": "the Arai card's fracture strain (Table 1): an input",
        # readings of the fits and of the Arai card, which
        # tests/test_materials.py::test_the_materials_page_s_fit_readings_are_the_cards asserts (to the digits typed)
        "over 401 log-spaced rates from 1 to": "materials.FIT_POINTS and FIT_RATES (the same test)",
        "is at 1 /s for every card": "the same test asserts every card's worst rate is 1 /s",
        "factor is 1 (its reference": "the Johnson-Cook factor at its reference rate: 1 by definition",
        "already above 1.": "1 + (r/D)^(1/q) > 1: by definition",
        "off by 10 % at 1 /s and by 6 % at": "the same test asserts 10 % and 6 %",
        "(1.74 against 1.64)": "the same test asserts both to two decimals",
        "and Weldox 460 E the error is 0.3-1.3 %": "the same test asserts the weak terms' range to 0.1 %",
        r"\sigma_0 / E = 0.083": "the same test asserts the card's eps_f = 0.09 - 505 / 71600 to 3 decimals",
    },
    "docs/studies/ballistic.md": {
        # the study's inputs (scenarios/ballistic_studies.py: FULL, QUICK, DT, T_END, SCATTER, READINGS)
        "7 x 7 / 9 x 9 plates)": "QUICK's grids: inputs",
        "8 speeds per ensemble, speeds 50-800 m/s)": "FULL's per_round and the limit's speeds: inputs",
        "likelihood-ratio 95 % interval": "the V50 interval's level: an input",
        "cov 5 % and fracture strain with cov 10 %": "SCATTER (ballistic.TABLE1_SCATTER): inputs",
        "t_end = 800 us": "T_END: an input",
        "s at 61, s at 81 (the critical step": "DT's grids: labels",
        '**"Why not 200 m/s"': "the paper's speed: an input",
        r"5 \times 10^{-8}": "DT[61]: an input",
        r"4 \times 10^{-8}": "DT[81]: an input",
        "a shared 2-core VM": "the machine: a name",
        "(Table 1), v_bl to +-1 m/s, V50 from 100 scattered runs": "FULL's tol and v50_runs: inputs",
        "and 64 runs each at 200-300 m/s": "part_sources' sample and speeds: inputs",
        "(uniform within the centre cell, Table 1 material)": "the paper's table of inputs: a name",
        "(The 50-100 m/s speed grid": "the ballistic-limit scene's SPEEDS, in steps of 50 and 100 m/s about these "
                                      "limits: inputs",
        "**The same on 31, 41, 61, 81 points a side**": "the grids part's grids: labels",
        "v_bl to +-1 m/s; V50 from 100 runs on 21, 40 runs on the others": "FULL's grids (tol, runs): inputs",
        "(21 x 21, +-1 m/s, speeds 50-1000 m/s) and the run at 200 m/s": "part_readings' grid, tol, speeds and "
                                                                          "the paper's speed: inputs",
        r"\pi/6 = 0.52": "arithmetic (tests/test_page_numbers.py::test_the_choices_page_s_element_masses_are_table1_s_arithmetic)",
    },
    "docs/guides/scenes.md": {
        "a line every 5 s": "progress.LINE_INTERVAL: a constant of the code",
        "(paper Fig. 7)": "the paper's figure number",
        "with 11, 21 and 81 points against": "the scene's grids: labels",
        "holds the 41-point beam below 1 % of the peak": "tests/test_linear_solver.py's bound itself (< 0.01)",
        "converges at an order below 2": "tests/test_linear_solver.py::test_cantilever_error_converges_at_about_second_"
                                         "order asserts 1.6-2.2 (the block's orders are below 2)",
        "an order between 1.5 and 2)": "the dispersion argument's range: theory, as that test's docstring gives it",
        "converge at order 2.": "the static and modal errors are second order (tests/test_linear_solver.py's static "
                                "tests assert 0 < err < 1/(n-1)^2)",
        "(paper Figs. 8-9)": "the paper's figure numbers",
        "holds the 41 x 41 plate below 3 % over the first period and 3.5 % over two": "tests/test_linear_solver.py's "
                                                                                       "bounds themselves",
        "(paper section 5.3, Table 1, Fig. 10)": "the paper's section, table and figure",
        "E = 71.6": "Table 1's Young's modulus: an input",
        "plate 120 x 120 x 6 mm,": "Table 1's plate: inputs",
        "MPa, 2700 kg/m³,": "the package's density: an input",
        "fracture at 9 % surface strain; ball 10 mm, 22.4 g, 200 m/s;": "Table 1's inputs",
        "(critical 9.0e-7 s)": "tests/test_impact.py::test_the_scenes_page_s_other_readings_of_the_table1_run reads it "
                               "and asserts the critical step to its two digits",
        "(100 frames)": "ball_impact's default frames (tests/test_page_numbers.py's ParaView frames test)",
        "((72, 60) mm at 200 m/s)": "the same test asserts the chart's node to the millimetre (200 m/s: the input)",
        "(to -167 mm by 400 us)": "the same test asserts the detached piece's lowest deflection to the millimetre",
        "| 18 us |": "the paper's time of that event: a label",
        "at about 11 us,": "tests/test_impact.py::test_first_fracture_is_at_the_centre_within_20_us asserts < 13 us",
        "6 broken joints at 18 us": "tests/test_impact.py::test_the_counts_at_18_and_41_us_come_in_the_square_symmetry_"
                                    "orbits reads it and asserts it exactly",
        "| 41 us |": "the paper's time of that event: a label",
        "yes: 205 yielded nodes, 14 broken joints": "the same test reads them and asserts them exactly",
        "| 160 us |": "the paper's time of that event: a label",
        "2 dx < r <= 8 dx": "the range of the measure: inputs of test_the_plastic_zone_is_longer_along_the_axes...",
        "about 3x larger on the axes": "that test asserts the ratio > 2.5 (and the scene reports it)",
        "| 315 us |": "the paper's time of that event: a label",
        "lost 97 % of its speed by 110 us": "tests/test_impact.py::test_the_ball_is_stopped_and_pushed_back_up asserts "
                                            "|v_z| < 3 % of 200 m/s from 110 us on while it drifts down",
        "drifts down at 5 m/s": "the same bound (< 6 m/s)",
        "from about 275 us: +45 m/s at 400 us": "test_the_scenes_page_s_other_readings_of_the_table1_run reads them "
                                                "and asserts the return to 5 us and the speed to the m/s",
        "initial 448 J": "1/2 m V0^2 of Table 1's ball (tests/test_impact.py asserts the kinetic energy at t = 0 to it)",
        "closes to 0.0061 %": "tests/test_impact.py::test_energy_ledger_closes_to_the_scheme_order_and_the_page_figure "
                              "reads it and asserts it to its two digits",
        "perforation at 200 m/s is": "the paper's speed: an input",
        '"Why not 200 m/s"': "a section's title: a name",
    },
    "docs/guides/ensembles.md": {
        "(up to 4, 8, ... per case: the load slots)": "structure.load_slots (powers of two >= 4): constants of the code",
        "box side of 33, 65, 129, 257, 385, 513, ... nodes (the next of 32, 64, 128, 256, 384, 512, 768, 1024, 1536,":
            "program.box_side + 1: test_the_ensembles_page_s_boxes_are_the_code_s (below) computes them",
        "rounded down to a power of two and at most 256 (128 at 21 x 21, 8 at 81 x 81)": "program.MAX_DEFAULT_CAPACITY "
            "and the first program's capacity: the same test computes them from the code",
        "(1000 samples)": "run()'s default samples: an input",
        "(tested to 1e-12,": "tests/test_ensemble.py's rtol itself",
        "up to 500 000 nodes)": "ensemble.FUSED_MAX_NODES: a constant of the code",
        "(20 000 steps on 21 x 21 with 1001 samples) runs within a few percent": "the benchmark's user path (inputs); "
            "test_the_ensembles_page_s_sample_cost_is_the_benchmark_s (below) asserts its rate within 5 % of the "
            "plate's in benchmark.json",
    },
    "docs/guides/getting_started.md": {
        "Python 3.10 or newer": "a program's version: a name",
        "ball impact (Table 1)": "the paper's table of inputs: a name",
        "A rigid ball of 10 mm radius and 22.4 g": "Table 1's ball: inputs",
        "120 x 120 x 6 mm, at 300 m/s": "Table 1's plate and the example's speed: inputs",
        "(yield stress 505 MPa)": "Table 1's yield stress: an input",
        "break at 9 % bending surface strain": "Table 1's fracture strain: an input",
        "the paper's Table 1, with": "the paper's table of inputs: a name",
        "(the paper's comes at 200 m/s)": "Table 1's speed: an input",
        "coarse 11 x 11 grid (the paper's has 21 x 21 points)": "the example's and the paper's grids: inputs",
        "the paper's 400 us": "Table 1's run length: an input",
        "step is 0.9 of": "the automatic step's safety factor: a model constant",
        "at about 68 m/s, and 22 joints have broken": "tests/test_docs.py::test_the_getting_started_guide_states_what_"
                                                     "its_example_prints runs the example and asserts both (to the m/s "
                                                     "and exactly)",
        "21 x 21 grid at 200 m/s with 100 frames": "ball_impact's defaults: inputs",
        "of the Table 1 impact": "the paper's table of inputs: a name",
        "writes K + 1 evenly": "the frame count of frames = K: a formula",
    },
    "docs/guides/sweeps.md": {
        "in windows to 2, 4, 8 t_end,": "the continuation's doubling windows (sweep/runner.py): constants of the code",
        "(None: 10 t_end;": "sweep.MAX_T_END_FACTOR: a constant of the code",
        "(default 10 t_end)": "sweep.MAX_T_END_FACTOR: a constant of the code",
        "default 10 x": "sweep.MAX_T_END_FACTOR: a constant of the code",
        "instead of from t = 0": "the start: a time",
        "after 10 s,": "the Dask client's connect timeout (sweep/executors.py): a constant of the code",
        "at most 2 tol wide": "the bisection's stop: 2 x tol, a constant of the code",
        "wider than 2 tol;": "the same constant",
        "On the Table 1 plate,": "the paper's table of inputs: a name",
        "gives 281.9 m/s in a 0.8 m/s bracket, as t_end = 1.2 ms does": "tests/test_undecided_runs.py::test_the_search_"
            "at_600_us_brackets_to_tol_and_agrees_with_the_search_at_1_2_ms reads both and asserts them to the digit "
            "(1.2 ms: that search's input)",
        "(run only to 600 us,": "that search's t_end: an input",
        "a search on 161 x 161 points with layered sections, not kept: three runs of one round went unstable, and "
        "the first of their reruns, alone on one thread, was still embedded at 2.4 ms of simulated time after 21 "
        "minutes": "history: the log of that search (the page says so)",
        "on 21 x 21 an impact off it": "the paper's grid: a label",
        "its 95 % band": "the band's level: an input",
        "(all four options, 21 x 21, scatter, 60 runs each)": "scenarios/ballistic_study.py's FULL: inputs",
        "a 7 x 7 plate and one option": "scenarios/ballistic_study.py's QUICK: inputs",
    },
    "docs/model.md": {
        "(eqs. 1-4)": "the paper's equation numbers",
        "(eqs. 5-7": "the paper's equation numbers",
        "(eqs. 8-12)": "the paper's equation numbers",
        "(eq. 14": "the paper's equation number",
        "follows eq. 12": "the paper's equation number",
        "gain, +4 % on a heavily fracturing plate when that release was tried": "history: the naive release, "
                                                                              "not kept (the page says so)",
        "(0 where the node": "zero by definition where there is no joint",
        "16 fibres of weight": "the section's fibre count: a model constant",
        "a block of 8 columns": "the averages' block width (sim/forces/fracture_length.py BLOCK): a model constant",
        "Pijaudier-Cabot and Bazant 1987": "a reference's year: a name",
        "Bazant and Jirasek 2002": "a reference's year: a name",
        "smooth at 0,": "the equation's point: a constant",
        "membrane strains 0,": "zero by definition in small mode",
        "(1 for its own points, 1/2 or 1 through a node's mean, 1/(cells": "the derivatives of the strains: "
                                                                           "constants of the operator",
        r"1.5 \theta^2 - (1.5 \theta_0 + G_c h / M_0) \theta + 0.5 \theta_0^2 = 0": "eq. 12's energy balance: "
                                                                                    "its constants",
        # the stress-resultant section points (tests/test_stress_resultant.py)
        "in place of 16 fibres": "the layered section's fibre count: a model constant",
        "backbone (eq. 12)": "the paper's equation number",
        "towards 1.": "the transition's limit: a constant of the model",
        "Along proportional strain paths to 20 yield strains the resultants stay within 0.15 of":
            "test_the_transition_under_combined_loading_stays_near_the_layered_section: the paths' length "
            "(an input of the test) and the bound it asserts",
        "measures 0.054 and 0.060)": "the same test's docstring: the measured largest differences it bounds "
                                     "at 0.15 (2.5x)",
    },
    "docs/index.md": {
        "Nagata (2017)": "the paper's year: a name",
        "(section 5.3, Table 1): a 10 mm ball at 200 m/s": "the paper's section and table, Table 1's ball and "
                                                           "speed: names and inputs",
    },
    "docs/layout.md": {
        # the four steps of adding a force
        **{item: "an item of a numbered list: a label" for item in (
            "A new force is: 1. one", "and its ; 2. its", "the state among them; 3. the", "field); 4. its")},
    },
    "docs/guides/using.md": {
        "at 2-2.7 times the layered sections' speed": "test_the_using_guide_s_speed_ratio_is_the_membrane_rate_data "
                                                      "(below) asserts it from membrane_rate.json",
        "(step load from t = 0)": "the start: a time",
    },
    "docs/theory/choices.md": {
        "2700 kg/m³": "the package's density: an input",
        "(3 mm in Table 1": "Table 1's element radius: an input",
        "(eq. 12": "the paper's equation number",
        "(fully plastic 1.5x)": "the rectangle's shape factor: a constant",
        "radius (3 mm)": "Table 1's element radius: an input",
        "(Table 1: 0.31 g,": "rho 4/3 pi r_e^3 of Table 1's inputs (checked below)",
        r"\pi/6 = 0.52": "arithmetic (checked below)",
        "tributary 0.58 g)": "rho h dx^2 of Table 1's inputs (checked below)",
    },
    "docs/api/index.md": {
        "(AISI 304, 6061-T6, 2024-T3, mild steel, Weldox 460 E, Arai et al. 2017)": "the cards' names",
    },
    "docs/api/studies.md": {
        "The Table 1 impact": "the paper's table of inputs: a name",
    },
    "docs/guides/restart.md": {
        "Table 1 impact with": "the paper's table of inputs: a name",
        "0.26 -> 0.33 s for one Table 1 impact to 300 us with 300 samples and 3.3-3.8 -> 4.0 s for 16 of them":
            "history: a note of that change's cost, measured once (the page says so); 300 us, 300 samples, 16 "
            "cases: its inputs",
    },
    "docs/guides/gpu.md": {
        "of 64 or 256 impacts": "ensemble sizes for the example: inputs",
        "is 441 nodes": "21 x 21: arithmetic of the grid",
        "the Table 1 impact, an ensemble": "the paper's table of inputs: a name",
        "(to 1e-12 of the peak)": "tests/test_gpu_parity.py's LINEAR_RTOL itself",
        "(to 1e-9 of the peak)": "tests/test_gpu_parity.py's BALL_RTOL itself",
        "(Mesa 22.3, Taichi 1.7.4;": "programs' versions: names",
        "they agreed to 1e-15 to 2e-14": "history: a note of one lavapipe run (the page says so; the test holds "
                                         "only its tolerances)",
        "no 64-bit": "a word size: a name",
        "NumPy's to 8e-15, tested": "tests/test_hardening.py's bound on the series' relative error itself",
        "after 65 535 iterations": "lavapipe's loop limit (2^16 - 1): a property of the driver",
    },
    "docs/theory/paper_model.md": {
        "(bending, paper eqs. 1, 3)": "the paper's equation numbers",
        "(twisting, eqs. 2, 4)": "the paper's equation numbers",
        "eqs. (5)-(6)": "the paper's equation numbers",
        "motion (7)": "the paper's equation number",
        "assemble (5)-(7)": "the paper's equation numbers",
        "(eqs. 8-12)": "the paper's equation numbers",
        "Fig. 4": "the paper's figure number",
        "(eqs. 13-14)": "the paper's equation numbers",
        "follows eq. 12": "the paper's equation number",
        "on 11 to 161 points": "the grids of the tests it names: labels",
        "(21, 41, 81 points)": "the beam test's grids: labels",
        "plate (21, 41)": "the plate test's grids: labels",
        "on 21 to 161 points": "the grids of the test: labels",
        "on 41 and 81 points while on 21 it": "the grids of the test: labels",
        "slopes reach 1)": "the impact margin's slope bound: a model constant",
        "step is 0.9 of it": "the automatic step's safety factor: a model constant",
        r"1.5 M_0 \theta_d - 1.5 M_0 \theta_0 + 0.5 M_0 \theta_0^2 / \theta_d = G_c h": "eq. 12's work: its constants",
        "1.5 M_0": "the rectangle's fully plastic moment: a constant",
    },
    "docs/common_errors.md": {
        "exits with status 1 (2 for a bad option or an unknown scene, 130 after Ctrl-C)": "the CLI's exit codes "
                                                                                          "(tests/test_cli.py)",
        "exit with status 2": "the CLI's exit code (tests/test_cli.py)",
        "(status 130;": "the CLI's exit code after Ctrl-C (tests/test_cli.py)",
        "here a 1 m x 1 m, 10 mm aluminium plate on a 9 x 9 grid": "the examples' plate: inputs",
        "the default: 0.9 x": "the automatic step's safety factor: a model constant",
        "needs a 4 x smaller step": "arithmetic: the limit goes as dx^2",
        "at most 4096 steps": "structure.MAX_CHUNK: a constant of the code",
        "up to 4096 steps": "structure.MAX_CHUNK: a constant of the code",
        "more than 10 % (of": "ensemble.RUNAWAY_ERROR: a constant of the code",
        "close it to 0.5 % or better": "test_the_studies_runs_close_their_ledgers_as_the_stability_page_says "
                                       "asserts the stored studies' largest |energy_error| in (5e-3 / 3, 5e-3)",
        "uses 0.1 mm)": "ball_impact's gap = 1e-4 m: an input",
        "Poisson's ratio 0 on": "the joints' only ratio: a model restriction",
        "corner (0, 0)": "the origin: a coordinate",
        "edge x = 0": "an edge's coordinate",
        "from t = 0": "the start: a time",
        "at t = 0 when": "the start: a time",
        r"-1 < \nu < 0.5": "the admissible range of Poisson's ratio: a model bound",
    },
    "README.md": {
        "Nagata (2017)": "the paper's year: a name",
        "section 5.3, Table 1": "the paper's section and table: names",
        "Table 1;": "the paper's table of inputs: a name",
        "a 10 mm ball at 200 m/s": "Table 1's ball and speed: inputs",
        "120 x 120 x 6 mm": "Table 1's plate: inputs",
        "yield stress 505 MPa": "Table 1's yield stress: an input",
        "break at 9 %": "Table 1's fracture strain: an input",
        "at 160 us": "the picture's time: an input of the rendering",
        "Fig. 10": "the paper's figure number",
        "on 2 shared CPU cores": "the machine: a name",
        "2 CPU cores": "the machine: a name",
        "its 25 slowest items": ".ci/run's --durations=25 (pyproject.toml): a setting",
        # the two labelled notes of a day's measurement (the README says so; the suite does not rerun them)
        "(2026-12-18;": "history: the date of the note on the install and the scene's run times",
        "the install about 1 min, the first run 31 s": "history: that day's note",
        "later runs 20 s": "history: that day's note",
        "(2026-12-25;": "history: the date of the note on .ci/run's times (commit 64f6fed)",
        "the fast set 9.0 min (741 tests), the slow set 15.8 min (71 tests, 10 of them skipped":
            "history: .ci/run's report of that day",
        "as a whole 25.9 min": "history: .ci/run's report of that day",
        # held by tests/test_readme.py::test_the_readmes_ballistic_limits_are_the_studies_data (to 1 m/s)
        "stopped at 200 m/s": "Table 1's speed; stopped since the limit the same test holds (282 m/s) is above it",
        "is 282 m/s with the default choices": "tests/test_readme.py holds it to ballistic_limit.json and "
                                              "ballistic_grids.json (rounded to 1 m/s)",
        "falls below 200 m/s": "tests/test_readme.py asserts every von Karman limit below 200 m/s",
        "(168-186 m/s": "tests/test_readme.py holds it to fracture_rules.json (1 m/s)",
        "and 188 m/s": "the same test",
        "178-198 m/s": "the same test",
    },
}
#: pages that type numbers in their prose and are not checked here, and why
NOT_CHECKED = {
    "docs/changelog.md": "history by nature: each entry gives the numbers of its day, never rerun",
}
NUMBER = re.compile(r"(?<![\w.])\d+(?:\.\d+)?(?:e[-+]?\d+)?(?![\w])")


#: the grid sizes (points a side) a page names as labels, where they are not a study's "searches"
GRIDS = {
    "docs/studies/large_deflection.md": lambda: {v["grid"] for v in json.loads(
        (REFERENCE / "large_deflection.json").read_text())["limits"].values()},
    # the grids of the tests the page quotes (tests/test_von_karman*.py): labels of their set-ups
    "docs/theory/large_deflections.md": lambda: {7, 11, 21, 41},
    "docs/paraview.md": lambda: {21},                # the Table 1 grid
    "docs/stability.md": lambda: {21},
    "docs/speed.md": lambda: {21, 31, 41, 81, 161},      # the grids of its studies: labels
    "docs/guides/ballistic_limit.md": lambda: {21},
    "docs/guides/gpu.md": lambda: {21},
    "docs/guides/scenes.md": lambda: {11, 21, 81},       # the cantilever, plate and Table 1 grids
    "docs/guides/ensembles.md": lambda: {21, 81},
    "docs/studies/ballistic.md": lambda: {int(n) for n in json.loads((REFERENCE / "ballistic_grids.json").read_text())["grids"]},
    "README.md": lambda: {21} | {e["grid"] for e in json.loads((REFERENCE / "fracture_rules.json").read_text())["searches"]},
    "docs/studies/time_step_and_grid.md": lambda: {r["points"] for part in ("time_step", "grid") for r in json.loads(
        (REFERENCE / "impact_convergence.json").read_text())[part]},               # the map's grid (stability_map.json keeps no grid list)
}
#: bare numbers a page may type anywhere, and why: on the ParaView page the values of the 0/1 flag
#: arrays and of the broken-joints count (0, 1 or 2) its tables and recipes describe
VALUES = {"docs/paraview.md": {"0", "1", "2"}}


def _cards_table():
    from taichi_dem.model import materials

    return [materials.table()]


def _sources_table():
    """The rows of docs/materials.md's sources table: each card's published inputs and citations
    (years, report, volume and page numbers), whose constants
    tests/test_materials.py::test_the_materials_page_s_sources_table_states_the_cards_inputs holds to
    the cards."""
    text = (ROOT / "docs" / "materials.md").read_text(encoding="utf-8")
    head = "| card | material | sources |"
    lines = text[text.index(head):].splitlines()
    return ["\n".join(lines[:next(i for i, line in enumerate(lines) if not line.startswith("|"))])]


#: page -> (the texts the code generates for it, the test that holds them to the page): their
#: numbers are the code's (or, for a table of inputs, the inputs a test holds to the code), not
#: typed readings (removed before the page is read)
HELD = {
    "docs/materials.md": (lambda: _cards_table() + _sources_table(),
                          "tests/test_materials.py::test_the_docs_page_shows_the_cards_table and "
                          "::test_the_materials_page_s_sources_table_states_the_cards_inputs"),
}


def grids(page: str) -> set:
    """The grid sizes of the study's data (points a side): on the page they are labels."""
    if page in GRIDS:
        return GRIDS[page]()
    data = REFERENCE / f"{Path(page).stem}.json"        # a study page: its searches' grids
    return {e["grid"] for e in json.loads(data.read_text())["searches"]} if data.is_file() else set()


#: a number in $...$ math that has the form of a reading: a mantissa times a power of ten (with its
#: sign), a percentage, or a decimal. Integers (2, 12, 1/2), exponents and indices are the
#: equations' constants and are not read; a decimal that is an equation's constant or an input
#: (the 1.5 of eq. 12, nu = 0.3) is allow-listed like any phrase.
READING = re.compile(r"(?<![\w.])[-+]?\d+(?:\.\d+)?\s*\\(?:times|cdot)\s*10\^(?:\{[-+]?\d+\}|\d)"
                     r"|(?<![\w.^{])\d+(?:\.\d+)?\s*\\?%|(?<![\w.^{])\d+\.\d+(?![\w.])")


def typed_numbers(text: str, block, allowed: dict, sizes: set, values=frozenset(), held=()):
    """([(number, context)] the prose of ``text`` types, [allowed phrases not found]): the prose is
    the page outside its data blocks (``block``, the pattern of scenarios/study_pages.py), the
    texts ``held`` (generated by the code and held to the page by a named test, e.g. a table),
    code fences, inline code, HTML comments and link targets; its $...$ math is read for readings
    only (``READING``). A phrase of ``allowed`` is removed from the prose and from the math."""
    for h in held:
        text = text.replace(h, " ")
    text = block.sub("", text)
    text = re.sub(r"^(```|~~~).*?^\1[^\n]*$", "", text, flags=re.S | re.M)
    text = re.sub(r"<!--.*?-->", "", text, flags=re.S)
    text = re.sub(r"`[^`]*`", "", text)
    maths = re.findall(r"\$\$.*?\$\$", text, flags=re.S)
    text = re.sub(r"\$\$.*?\$\$", "", text, flags=re.S)
    maths += re.findall(r"\$[^$]*\$", text)
    text = re.sub(r"\$[^$]*\$", "", text)
    text = re.sub(r"\]\([^)]*\)", "]", text)
    text = " ".join(text.split())
    math_text = " ".join(" ".join(m.split()) for m in maths)
    missing = []
    for phrase in allowed:
        # whole: not part of a longer number on either side ("7 x 10^-4" is not in "3.7 x 10^-4")
        pattern = (r"(?<![\d.])" if phrase[:1].isdigit() else "") + re.escape(" ".join(phrase.split())) + r"(?!\.?\d)"
        text, n = re.subn(pattern, " ", text)
        math_text, k = re.subn(pattern, " ", math_text)
        if not n + k:
            missing.append(phrase)
    ok = lambda m: " " if int(m.group(1)) in sizes else m.group()
    text = re.sub(r"\b(\d+) x \1\b", ok, text)
    text = re.sub(r"\b(\d+)(?= points?\b|-point\b)", ok, text)
    found = [(m.group(), text[max(0, m.start() - 40):m.end() + 20]) for m in NUMBER.finditer(text)
             if m.group() not in values]
    found += [(m.group(), "$" + math_text[max(0, m.start() - 40):m.end() + 20] + "$")
              for m in READING.finditer(math_text)]
    return found, missing


def held(page: str) -> list:
    """The texts of ``page`` that the code generates and a named test holds to the page (``HELD``)."""
    return [t for t in HELD[page][0]()] if page in HELD else []


def test_the_study_pages_type_no_measured_number_in_their_prose(study):
    block = study("study_pages").BLOCK
    for page, allowed in ALLOWED.items():
        found, missing = typed_numbers((ROOT / page).read_text(encoding="utf-8"), block, allowed, grids(page),
                                      VALUES.get(page, ()), held(page))
        assert not found, f"{page}: numbers typed in the prose (generate them in a data block, or allow-list " \
                          f"them here with the reason):\n" + "\n".join(f"  {n!r} in ...{c}..." for n, c in found)
        assert not missing, f"{page}: allow-listed phrases no longer on the page (drop them here): {missing}"


def test_every_page_that_types_numbers_is_checked_or_says_why_not(study):
    """A docs page with numbers in its prose is either checked (``ALLOWED``) or listed in
    ``NOT_CHECKED`` with the reason; a listed page that is gone, or that types no number any more,
    is dropped from the list."""
    block = study("study_pages").BLOCK
    docs = ROOT / "docs"
    typed = {p.relative_to(ROOT).as_posix() for p in docs.rglob("*.md") if "_build" not in p.parts
             and typed_numbers(p.read_text(encoding="utf-8"), block, {}, set())[0]}
    assert not set(ALLOWED) & set(NOT_CHECKED)
    assert typed - set(ALLOWED) - set(NOT_CHECKED) == set(), "pages with typed numbers, neither checked nor listed"
    assert set(NOT_CHECKED) <= typed, f"listed, but no longer typing numbers: {set(NOT_CHECKED) - typed}"


def test_a_number_typed_into_the_prose_is_found(study, tmp_path):
    """The check itself can fail: a page with one sentence of a typed reading added is reported, and
    for that number only."""
    block = study("study_pages").BLOCK
    for page, allowed in ALLOWED.items():
        text = (ROOT / page).read_text(encoding="utf-8")
        i = text.find("<!-- data:")
        i = i if i >= 0 else text.index("\n\n") + 2          # a page without blocks: after its first paragraph
        forged = tmp_path / Path(page).name
        on = f" on {max(grids(page))} points" if grids(page) else ""       # a grid label is not a reading
        forged.write_text(text[:i] + f"The plate also rang at 123.4 m/s{on}, its "
                          f"error $\\epsilon = -4.56 \\times 10^{{-3}}$ after $2 \\pi$ and $M = 0.78 M_0$.\n\n" + text[i:],
                          encoding="utf-8")
        found, missing = typed_numbers(forged.read_text(encoding="utf-8"), block, allowed, grids(page),
                                        VALUES.get(page, ()), held(page))
        assert sorted(n for n, _ in found) == sorted(["123.4", "-4.56 \\times 10^{-3}", "0.78"]) and not missing, \
            (page, found, missing)


def test_the_theory_page_s_derived_numbers_hold():
    """The numbers docs/theory/large_deflections.md derives from the inputs it states are that
    arithmetic (allow-listed above as derived)."""
    assert round(0.9 / math.sqrt(2.1), 2) == 0.62
    assert round(0.9 ** 2, 2) == 0.81 and round(1 / 0.81, 2) == 1.23          # "1/0.81 = 1.23" (the safety squared)
    assert round(100 * 505e6 / 71.6e9, 1) == 0.7                 # sigma_0 / E of Table 1, "0.7 %"
    axial = 1 / math.sin(39 * math.pi / 80) - 1                  # 41 points: the axial chain's dt above dx / c
    assert 0.0005 < axial < 0.001                                # "within 0.1 %"
    cs = lambda r, d, q: 1 + (r / d) ** (1 / q)
    assert round(cs(40.0, 40.4, 5.0), 1) == 2.0 and round(cs(1000.0, 40.4, 5.0), 1) == 2.9
    x_r = lambda s0, e, dt, d, q: (1e-10 * s0 / (e * dt * d)) ** (1 / q)
    assert round(100 * x_r(310e6, 200e9, 0.33e-6, 100.0, 10.0)) == 15     # scenarios/material_cost.py's STEEL
    assert round(100 * x_r(505e6, 70e9, 0.1e-6, 6500.0, 4.0), 1) == 0.6




def test_the_choices_page_s_element_masses_are_table1_s_arithmetic():
    """docs/theory/choices.md: the element sphere's mass of Table 1 (r_e = 3 mm) and the tributary
    mass of an interior node (6 mm spacing, 6 mm plate), rho = 2700 kg/m^3."""
    rho, r_e, h, dx = 2700.0, 3e-3, 6e-3, 6e-3
    sphere, tributary = rho * 4 / 3 * math.pi * r_e**3, rho * h * dx * dx
    assert (round(1e3 * sphere, 2), round(1e3 * tributary, 2), round(math.pi / 6, 2)) == (0.31, 0.58, 0.52)
    assert sphere / tributary == pytest.approx(math.pi / 6)


def test_the_using_guide_s_speed_ratio_is_the_membrane_rate_data():
    """docs/guides/using.md: the resultant links run "at 2-2.7 times" the layered sections' speed:
    the range over the grids of the stored stepping-rate study (outputs/reference/membrane_rate.json)."""
    rows = json.loads((REFERENCE / "membrane_rate.json").read_text())["rows"]
    ratios = [r["resultant"]["rate_Mnups"] / r["von_karman"]["rate_Mnups"] for r in rows]
    assert len(ratios) >= 3 and 2.0 <= min(ratios) < 2.1 and round(max(ratios), 1) == 2.7, ratios

def test_the_ensembles_page_s_boxes_are_the_code_s():
    """docs/guides/ensembles.md: the box sides of a first program (box_side + 1), the box sides they
    are one more than, and the case slots of a first program at 21 x 21 and 81 x 81 (as many as fit
    BOX_NODES nodes, rounded down to a power of two, at most MAX_DEFAULT_CAPACITY)."""
    from taichi_dem.sim import program

    page = " ".join((ROOT / "docs" / "guides" / "ensembles.md").read_text(encoding="utf-8").split())
    sides = [program.box_side(n) for n in (1, 33, 65, 129, 257, 385, 513, 769, 1025)]
    assert sides == [32, 64, 128, 256, 384, 512, 768, 1024, 1536]
    assert f"box side of {', '.join(str(s + 1) for s in sides[:6])}, ... nodes (the next of " \
           f"{', '.join(map(str, sides))}, ..." in page
    assert program.BOX_NODES == 1 << 18 and program.MAX_DEFAULT_CAPACITY == 256

    def slots(n):      # program.lease's default capacity of a first program of an n x n grid
        b = program.box_side(n) + 1
        return max(1, min(program.MAX_DEFAULT_CAPACITY, 1 << max(0, (program.BOX_NODES // (b * b)).bit_length() - 1)))

    assert f"({slots(21)} at 21 x 21, {slots(81)} at 81 x 81)" in page, (slots(21), slots(81))


def test_the_ensembles_page_s_sample_cost_is_the_benchmark_s():
    """docs/guides/ensembles.md: the user-path benchmark (20 000 steps on 21 x 21, 1001 samples) runs
    "within a few percent" of the plate's stepping rate (outputs/reference/benchmark.json)."""
    data = json.loads((REFERENCE / "benchmark.json").read_text())
    user = next(r for r in data["user_path"] if r["n"] == 21)
    plate = next(r for r in data["plate"] if r["n"] == 21)
    assert (user["steps"], user["samples"]) == (20000, 1001)
    rate = user["steps"] * 21 * 21 / user["taichi_run_s"] / 1e6
    assert rate > 0.95 * plate["taichi_fused_Mnups"], (rate, plate["taichi_fused_Mnups"])

def test_the_paraview_page_s_angles_are_table1_s_arithmetic():
    """docs/paraview.md's yield and fracture angles of the Table 1 plate: theta_0 = M_0 dx / D with
    M_0 = sigma_0 h^2 / 6, D = E h^3 / 12 (per unit width), and theta_d = 2 eps_d dx / h."""
    e, s0, h, dx, eps_d = 71.6e9, 505e6, 6e-3, 6e-3, 0.09
    assert round(s0 * h**2 / 6 * dx / (e * h**3 / 12), 3) == 0.014
    assert round(2 * eps_d * dx / h, 2) == 0.18


def _ledgers(data, acc):
    if isinstance(data, dict):
        for key, value in data.items():
            if "energy_error" in key and isinstance(value, (int, float)):
                acc.append(abs(value))
            else:
                _ledgers(value, acc)
    elif isinstance(data, list):
        for value in data:
            _ledgers(value, acc)
    return acc


def test_the_studies_runs_close_their_ledgers_as_the_stability_page_says():
    """docs/stability.md: "the studies' runs close to 5e-3 or better": the largest |energy_error|
    that the stored studies keep (every JSON of outputs/reference/ with such a reading) is below
    5e-3, and not far below (a third of it), so the page's figure is the data's."""
    errors = [e for f in sorted(REFERENCE.glob("*.json")) for e in _ledgers(json.loads(f.read_text()), [])]
    assert len(errors) > 100
    assert 5e-3 / 3 < max(errors) < 5e-3, max(errors)


def test_the_paraview_page_s_frames_are_the_scene_s_defaults():
    """docs/paraview.md's "101 frames, every 4 us over 400 us" is ball_impact's defaults."""
    import inspect

    from taichi_dem.studies.scenes import ball_impact

    p = inspect.signature(ball_impact.run).parameters
    frames, t_end = p["frames"].default, p["t_end"].default
    assert (frames + 1, round(1e6 * t_end / frames, 9), round(1e6 * t_end, 9)) == (101, 4.0, 400.0)


def test_a_reading_whose_words_its_data_no_longer_bear_is_refused(study):
    """The generated readings also say things in words ("leaves that band upwards"): a study rerun
    whose data contradict them stops the rewrite instead of printing them (here the 161-point limit
    with membrane action moved into the band of the coarser grids)."""
    res = json.loads((REFERENCE / "fracture_rules.json").read_text())
    study("fracture_rules").table(res, "findings")          # the committed data bear them out
    e = next(e for e in res["searches"] if (e["kinematics"], e["grid"], e["rule"]) == ("von_karman", 161, "strain"))
    e["v_bl"] = 176.0
    with pytest.raises(ValueError, match="leaves that band upwards"):
        study("fracture_rules").table(res, "findings")


def test_the_ballistic_page_s_words_are_refused_where_its_data_no_longer_bear_them(study):
    """docs/studies/ballistic.md's readings in words (scenarios/ballistic_studies.py's grid_findings,
    conclusion): a reading that perforated at 200 m/s, or finest grids whose limits agreed, would
    stop the rewrite instead of printing "no reading perforates" or "without a trend that settles"."""
    bs = study("ballistic_studies")
    load = lambda name: json.loads((REFERENCE / name).read_text())
    readings, options, grids = load("ballistic_readings.json"), load("ballistic_options.json"), load("ballistic_grids.json")
    bs.table([readings, options], "conclusion")
    bs.table(grids, "grid_findings")
    readings["readings"][3]["at_200"]["outcome"] = "perforation"
    with pytest.raises(ValueError, match="perforates at 200 m/s"):
        bs.table([readings, options], "conclusion")
    for key, e in grids["grids"]["81"]["options"].items():
        e["v_bl"] = grids["grids"]["61"]["options"][key]["v_bl"] + 1.0
    with pytest.raises(ValueError, match="settles"):
        bs.table(grids, "grid_findings")


def test_the_speed_page_s_words_are_refused_where_its_data_no_longer_bear_them(study):
    """docs/speed.md's readings in words (scenarios/membrane_rate.py, membrane_cost.py and
    material_cost.py's findings): data that no longer bore "about half", "out of line" or
    "unchanged within the noise" stop the rewrite instead of printing them."""
    load = lambda name: json.loads((REFERENCE / name).read_text())
    after, before = load("membrane_rate.json"), load("membrane_rate_before.json")
    study("membrane_rate").table([after, before], "findings")
    after["rows"][-1]["ratio_resultant"] = 0.3
    with pytest.raises(ValueError, match="about half"):
        study("membrane_rate").table([after, before], "findings")
    cost = load("membrane_cost.json")
    study("membrane_cost").table(cost, "findings")
    cost["rows"][0]["mean"]["small"] = cost["rows"][1]["mean"]["small"]
    with pytest.raises(ValueError, match="out of"):
        study("membrane_cost").table(cost, "findings")
    mc = load("material_cost.json")
    study("material_cost").table(mc, "noise")
    mc["rows"][1]["laws"]["von_mises"]["rate_Mnups"] *= 3
    with pytest.raises(ValueError, match="unchanged within the noise"):
        study("material_cost").table(mc, "noise")


def test_the_stress_resultant_paragraph_refuses_data_that_no_longer_bear_it(study):
    """docs/studies/fracture_rules.md: "within 2 % of the layered sections' limit on every grid" is
    computed from the JSON; a stress-resultant limit 5 % off stops the rewrite instead of printing it."""
    import pytest

    res = json.loads((REFERENCE / "fracture_rules.json").read_text())
    study("fracture_rules").table(res, "stress_resultant")          # the committed data bear it out
    e = next(e for e in res["searches"] if (e["kinematics"], e["grid"]) == ("von_karman_stress_resultant", 41))
    e["v_bl"] *= 1.05
    with pytest.raises(ValueError, match="no longer within 2 %"):
        study("fracture_rules").table(res, "stress_resultant")
