"""The GPU code path gives the CPU's answers.

Each backend runs in its own process (Taichi initialises once per process): the CPU, Vulkan (on
a machine without a GPU this is Mesa's software driver lavapipe, `apt-get install
mesa-vulkan-drivers libvulkan1`, which runs the very SPIR-V a GPU would get) and CUDA. A backend
that is not installed here is skipped with the reason; one that is installed (a Vulkan ICD file
whose driver and libvulkan load; libcuda that initialises and sees a device: conftest's
gpu_backend_installed) must run: td.init falling back to the CPU there is a failure.

On the GPU backends a step is one launch of parallel loops (stepping="per_step"), on the CPU a
serial fused loop; both are the same arithmetic, except that sums by atomic addition (the
ball's contact force, the diagnostics) are added in another order. What we measured with
lavapipe (Mesa 22.3, Taichi 1.7.4), relative to each history's peak:

- linear plate, 21 x 21, 300 steps at the same dt: deflections agree to ~1e-15;
- ball impact (Table 1, 200 m/s, 1500 steps = 150 us, yield and fracture): all histories agree
  to <= 2e-14, the same joints yield and break at the same samples;
- von Karman impact (Table 1 at 400 m/s, layered sections, 600 steps): histories agree to ~1e-15.

Mesa's lavapipe ends a loop after 65 535 iterations in one shader invocation (counted over every
pass through that loop; its loop limiter): a serial loop run long in one launch gives wrong numbers
past that point on lavapipe only (a loop whose 60 Newton iterations ran with a flag rather than a
break, and `while` loops in the fibres' float64 power, did; both are gone), which is why the
one-thread helpers (section_path) launch in short pieces.

The tolerances below (1e-12 linear, 1e-9 ball) leave a margin of about 1000 x and 1e5 x: the
nonlinear run amplifies round-off, and a GPU may fuse multiply-adds differently from lavapipe.
"""
import json
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest

# the slow set: with lavapipe installed, compiling the driver's kernels for Vulkan with an empty
# kernel cache is the suite's longest item (the module's fixture runs every backend at once)
pytestmark = pytest.mark.slow

ROOT = pathlib.Path(__file__).resolve().parents[1]
LINEAR_RTOL = 1e-12
BALL_RTOL = 1e-9
BALL_STEPS = 1500
ENSEMBLE_STEPS = 1000
LINEAR_STEPS = 300
LINEAR_DT = 3.8e-5       # the same explicit step on every backend (critical: 4.23e-5 s)

DRIVER = r'''
import json, sys, warnings
import numpy as np
import taichi_dem as td

arch, out = sys.argv[1], sys.argv[2]
dt, linear_steps, ball_steps = float(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5])
ens_steps = int(sys.argv[6])
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    used = td.init(arch)
info = {"requested": arch, "used": used,
        "warnings": [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)]}
if arch != "cpu" and used == "cpu":
    json.dump(info, open(out + ".json", "w"))
    sys.exit(0)

from taichi_dem.studies.scenes import ball_impact as B
from taichi_dem.studies.scenes import plate_step as P

# (a) linear plate: simply supported 21 x 21, centre step load
c = (0.5 * P.A, 0.5 * P.A)
sim = td.Simulation(P.plate(21), loads=[td.PointLoad(at=c, force=P.P)], dt=dt)
res = sim.run(linear_steps * sim.dt, probes={"centre": c}, samples=30)
lin = {"lin_t": res.t, "lin_centre": res.probes["centre"], "lin_w": sim.snapshot()["w"],
        "lin_kinetic": res.series["kinetic_energy"], "lin_elastic": res.series["elastic_energy"]}
info["linear_stepping"] = sim.stepping
info["linear_energy_error"] = float(np.abs(res.series["energy_error"]).max())
sim.close()

# (b) the ball impact of Table 1 (yield, fracture, Hertz contact)
sim = B.table1_simulation()
res = sim.run(ball_steps * sim.dt, probes={"centre": (0.06, 0.06)}, samples=ball_steps // 10)
snap = sim.snapshot()
ball = {"ball_t": res.t, "ball_centre": res.probes["centre"], "ball_z": res.ball_position[:, 2],
         "ball_vz": res.ball_velocity[:, 2], "ball_w": snap["w"], "ball_theta_p_x": snap["theta_p_x"],
         "ball_intact_x": snap["intact_x"].astype(int), "ball_intact_y": snap["intact_y"].astype(int)}
for k, v in res.series.items():
    ball["ball_series_" + k] = v
info["ball_outcome"] = B.outcome(res, sim)["outcome"]
info["ball_stepping"] = sim.stepping
sim.close()

# (c) an ensemble of impacts (three speeds, joint and element fracture, Hertz and linear contact,
# tributary and sphere masses, failed elements meeting the ball or vanishing: one structure, one
# launch per step on a GPU), stopped once each ball is decided
cases = [B.table1_case(150.0), B.table1_case(250.0, fracture_mode="element"),
         B.table1_case(300.0, contact_law="linear"), B.table1_case(250.0, element_mass="sphere"),
         B.table1_case(300.0, fracture_mode="element", failed_elements="vanish")]
ens = td.Ensemble(cases)
results = ens.run(ens_steps * 1e-7, samples=ens_steps // 20, stop=td.stop.ball_decided)
info["ensemble_structures"] = len(ens.structures)
ensemble = {}
for k, r in enumerate(results):
    ensemble[f"ens{k}_t"] = r.t
    ensemble[f"ens{k}_vz"] = r.ball_velocity[:, 2]
    ensemble[f"ens{k}_broken"] = r.series["broken_joints"]
    ensemble[f"ens{k}_plastic"] = r.series["plastic_work"]
    ensemble[f"ens{k}_w"] = ens.snapshot(k)["w"]
ens.close()
info["ensemble_cases"] = len(cases)

# (d) plastic twisting joints (a structure of its own: plastic state per twist cell), with the
# other two readings
sim = B.table1_simulation(300.0, fracture_mode="element", failed_elements="vanish", element_mass="sphere",
                          twisting="plastic")
res = sim.run(ens_steps * sim.dt, samples=ens_steps // 20)
snap = sim.snapshot()
twist = {"tw_t": res.t, "tw_vz": res.ball_velocity[:, 2], "tw_w": snap["w"], "tw_theta_p_twist": snap["theta_p_twist"],
         "tw_plastic": res.series["plastic_work"], "tw_broken": res.series["broken_joints"],
         "tw_fracture": res.series["fracture_energy"], "tw_error": res.series["energy_error"]}
info["twist_stepping"] = sim.stepping
sim.close()

# (e) von Karman kinematics with the layered sections, surface-strain fracture and 3D contact
sim = B.table1_simulation(400.0, kinematics="von_karman")
res = sim.run(ens_steps * sim.dt, samples=ens_steps // 20)
snap = sim.snapshot()
vk = {"vk_t": res.t, "vk_vz": res.ball_velocity[:, 2], "vk_vx": res.ball_velocity[:, 0], "vk_w": snap["w"],
      "vk_u": snap["u"], "vk_theta_p_x": snap["theta_p_x"], "vk_plastic": res.series["plastic_work"],
      "vk_broken": res.series["broken_joints"], "vk_membrane": res.series["membrane_energy"],
      "vk_fracture": res.series["fracture_energy"], "vk_error": res.series["energy_error"]}
info["vk_stepping"] = sim.stepping
sim.close()

# (f) an elastic von Karman plate with Poisson's ratio (the cells' plane-stress coupling) and
# sliding in-plane edges on x, held on y, under pressure, from a rough in-plane start
mat = td.Material(young=70e9, density=2700.0, poisson=0.3)
plate = td.Plate(size=(1.0, 0.8), shape=(15, 13), thickness=0.01, material=mat,
                 edges={e: "simply_supported" for e in ("x0", "x1", "y0", "y1")},
                 inplane={"x0": "sliding", "x1": "sliding", "y0": "held", "y1": "held"})
rng = np.random.default_rng(5)
sim = td.Simulation(plate, loads=[td.PressureLoad(2e5)], kinematics="von_karman",
                    initial_u=1e-6 * rng.standard_normal(plate.shape), initial_v=1e-6 * rng.standard_normal(plate.shape))
res = sim.run(ens_steps * sim.dt, samples=ens_steps // 20)
snap = sim.snapshot()
nu = {"nu_w": snap["w"], "nu_u": snap["u"], "nu_v": snap["v_inplane"], "nu_Nx": snap["N_x"],
      "nu_membrane": res.series["membrane_energy"], "nu_error": res.series["energy_error"]}
sim.close()

# (g) a clamped steel beam with membrane action whose fibres harden (power law) and follow the
# Cowper-Symonds rate law, under a central step load past its collapse load
mat = td.Material(young=210e9, density=7850.0, yield_stress=250e6, hardening=td.PowerHardening(500e6, 0.3),
                  rate=td.CowperSymonds(40.4, 5.0))
beam = td.Plate(size=(0.2, 0.01), shape=(41, 1), thickness=0.002, material=mat, edges={"x0": "clamped", "x1": "clamped"})
sim = td.Simulation(beam, loads=[td.PointLoad(at=(0.1, 0.005), force=300.0)], kinematics="von_karman")
res = sim.run(ens_steps * sim.dt, samples=ens_steps // 20)
snap = sim.snapshot()
hr = {"hr_w": snap["w"], "hr_u": snap["u"], "hr_plastic": res.series["plastic_work"],
      "hr_membrane": res.series["membrane_energy"], "hr_error": res.series["energy_error"]}
sim.close()

# (h) the fibre law alone, driven through a cyclic path by section_path (a serial loop in short
# launches) with each hardening and rate law
from taichi_dem.sim.forces.section import section_path
s = np.linspace(0.0, 1.0, 2001)
e0, k0 = 300e6 / 70e9, 2 * 300e6 / (70e9 * 0.006)
laws = {"lin": dict(hardening=td.LinearHardening(5e9)), "pow": dict(hardening=td.PowerHardening(114e6, 0.42)),
        "rate": dict(rate=td.CowperSymonds(40.4, 5.0), dt=2e-8),
        "both": dict(hardening=td.PowerHardening(114e6, 0.42), rate=td.CowperSymonds(40.4, 5.0), dt=2e-8)}
sp = {}
for name, law in laws.items():
    r = section_path(3 * e0 * np.sin(5 * s) * s, 6 * k0 * np.sin(9 * s) * (1 - 0.5 * s), young=70e9,
                     yield_stress=300e6, thickness=0.006, width=0.01, **law)
    for key in ("N", "M", "plastic_work"):
        sp[f"sp_{name}_{key}"] = r[key]

# (i) von Mises section points (Poisson's ratio 0.33 in the plastic range, power-law hardening):
# the Table 1 impact at 400 m/s in von Karman mode, with fracture on the surface strain
sim = B.table1_simulation(400.0, kinematics="von_karman", poisson=0.33, hardening=td.PowerHardening(477e6, 0.52))
res = sim.run(ens_steps * sim.dt, samples=ens_steps // 20)
snap = sim.snapshot()
vm = {"vm_t": res.t, "vm_vz": res.ball_velocity[:, 2], "vm_w": snap["w"], "vm_u": snap["u"],
      "vm_ps": snap["plastic_strain"], "vm_plastic": res.series["plastic_work"], "vm_broken": res.series["broken_joints"],
      "vm_fracture": res.series["fracture_energy"], "vm_error": res.series["energy_error"]}
sim.close()

# (j) von Karman with resultant links (section="resultant": the paper's joints beside axial
# links that yield in N and are cut at broken joints), Table 1 at 400 m/s
sim = B.table1_simulation(400.0, kinematics="von_karman", section="resultant")
res = sim.run(ens_steps * sim.dt, samples=ens_steps // 20)
snap = sim.snapshot()
vr = {"vr_t": res.t, "vr_vz": res.ball_velocity[:, 2], "vr_w": snap["w"], "vr_u": snap["u"],
      "vr_eps_p_x": snap["eps_p_x"], "vr_weight_x": snap["link_weight_x"], "vr_plastic": res.series["plastic_work"],
      "vr_broken": res.series["broken_joints"], "vr_fracture": res.series["fracture_energy"],
      "vr_error": res.series["energy_error"]}
info["vr_stepping"] = sim.stepping
sim.close()

# (k) the paper's joints breaking on their strains averaged over 15 mm (Material.fracture_length),
# Table 1 at 350 m/s
sim = B.table1_simulation(350.0, fracture_length=0.015)
res = sim.run(ens_steps * sim.dt, samples=ens_steps // 20)
snap = sim.snapshot()
fl = {"fl_t": res.t, "fl_vz": res.ball_velocity[:, 2], "fl_w": snap["w"], "fl_nl_x": snap["nonlocal_strain_x"],
      "fl_intact_x": snap["intact_x"].astype(int), "fl_broken": res.series["broken_joints"],
      "fl_plastic": res.series["plastic_work"], "fl_fracture": res.series["fracture_energy"],
      "fl_error": res.series["energy_error"]}
info["fl_stepping"] = sim.stepping
sim.close()
np.savez(out + ".npz", **lin, **ball, **ensemble, **twist, **vk, **nu, **hr, **sp, **vm, **vr, **fl)
json.dump(info, open(out + ".json", "w"))
'''


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env.setdefault("TAICHI_DEM_CACHE", str(ROOT / ".taichi_cache"))
    env.pop("TI_ARCH", None)
    return env


@pytest.fixture(scope="module")
def runs(tmp_path_factory, gpu_backend_installed):
    """Run the driver on every backend at once (one process each); {arch: (info, arrays or None)}.
    The CPU reference runs alongside where a GPU backend is installed, else only if a GPU run
    still produced arrays (then the detection missed it); otherwise every test skips."""
    folder = tmp_path_factory.mktemp("gpu_parity")
    installed = {arch: gpu_backend_installed(arch) for arch in ("vulkan", "cuda")}

    def start(arch):
        out = folder / arch
        return out, subprocess.Popen([sys.executable, "-c", DRIVER, arch, str(out), repr(LINEAR_DT),
                                      str(LINEAR_STEPS), str(BALL_STEPS), str(ENSEMBLE_STEPS)],
                                     cwd=ROOT, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    def collect(out, proc):
        try:
            _, err = proc.communicate(timeout=1200)
        except subprocess.TimeoutExpired:
            proc.kill()
            _, err = proc.communicate()
        info_path = out.with_suffix(".json")
        if proc.returncode != 0 or not info_path.exists():
            return {"error": f"exit status {proc.returncode}", "stderr": err[-4000:]}, None
        info = json.loads(info_path.read_text())
        arrays = dict(np.load(out.with_suffix(".npz"))) if out.with_suffix(".npz").exists() else None
        return info, arrays

    archs = ["vulkan", "cuda"] + (["cpu"] if any(installed.values()) else [])
    procs = {arch: start(arch) for arch in archs}
    results = {arch: collect(*procs[arch]) for arch in archs}
    if "cpu" not in results:
        ran = [a for a in ("vulkan", "cuda") if results[a][1] is not None or "error" in results[a][0]]
        results["cpu"] = collect(*start("cpu")) if ran else ({"not_run": "no GPU backend ran"}, None)
    for arch, evidence in installed.items():
        results[arch][0]["installed"] = evidence
    return results


def _backend(runs, arch):
    info, arrays = runs[arch]
    if "error" in info:
        pytest.fail(f"the {arch} run failed ({info['error']}):\n{info['stderr']}")
    if arrays is None:
        fell_back = "; ".join(info.get("warnings") or ["(no warning)"])
        if arch != "cpu" and info.get("installed"):
            pytest.fail(f"{arch} is installed here ({info['installed']}), yet td.init fell back to the CPU: "
                        + fell_back)
        pytest.skip(f"{arch} is not installed here (conftest.gpu_backend_installed found no driver); td.init "
                    f"fell back to the CPU: " + fell_back)
    assert info["used"] == arch
    return info, arrays


def _rel(a, b):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    scale = np.abs(a).max()
    return float(np.abs(a - b).max() / scale) if scale > 0 else float(np.abs(b).max())


def _first(series, t):
    idx = np.flatnonzero(series > 0)
    return int(idx[0]) if idx.size else None


@pytest.mark.parametrize("arch", ["vulkan", "cuda"])
def test_linear_plate_matches_the_cpu_to_round_off(runs, arch):
    info, gpu = _backend(runs, arch)            # first: a GPU backend installed but not started fails
    cpu_info, cpu = _backend(runs, "cpu")
    assert info["linear_stepping"] == "per_step" and cpu_info["linear_stepping"] == "fused"
    assert np.array_equal(cpu["lin_t"], gpu["lin_t"])
    assert np.abs(cpu["lin_w"]).max() > 0      # the load did something
    print(f"{arch} vs cpu, linear plate:", {k: _rel(cpu[k], gpu[k]) for k in ("lin_w", "lin_centre")})
    for key in ("lin_w", "lin_centre", "lin_kinetic", "lin_elastic"):
        assert _rel(cpu[key], gpu[key]) <= LINEAR_RTOL, (key, _rel(cpu[key], gpu[key]))
    assert info["linear_energy_error"] < 1e-12


@pytest.mark.parametrize("arch", ["vulkan", "cuda"])
def test_ball_impact_matches_the_cpu(runs, arch):
    info, gpu = _backend(runs, arch)            # first: a GPU backend installed but not started fails
    cpu_info, cpu = _backend(runs, "cpu")
    assert np.array_equal(cpu["ball_t"], gpu["ball_t"])
    # the same events
    s = "ball_series_"
    for counter in ("yielded_joints", "broken_joints", "contact_force"):
        a, b = _first(cpu[s + counter], cpu["ball_t"]), _first(gpu[s + counter], gpu["ball_t"])
        assert a is not None and b is not None and abs(a - b) <= 2, (counter, a, b)
    assert abs(cpu[s + "broken_joints"][-1] - gpu[s + "broken_joints"][-1]) <= 1
    assert cpu[s + "broken_joints"][-1] > 0 and cpu[s + "yielded_joints"][-1] > 0
    assert info["ball_outcome"] == cpu_info["ball_outcome"]
    # the same histories and final state
    keys = ["ball_centre", "ball_z", "ball_vz", "ball_w", "ball_theta_p_x"] + \
           [k for k in cpu if k.startswith(s) and k != s + "energy_error"]
    worst = {k: _rel(cpu[k], gpu[k]) for k in keys}
    print(f"{arch} vs cpu, ball impact, largest relative differences:",
          sorted(worst.items(), key=lambda kv: -kv[1])[:4])
    assert max(worst.values()) <= BALL_RTOL, worst
    assert np.abs(cpu[s + "energy_error"] - gpu[s + "energy_error"]).max() <= BALL_RTOL
    assert (cpu["ball_intact_x"] == gpu["ball_intact_x"]).mean() > 0.99
    assert (cpu["ball_intact_y"] == gpu["ball_intact_y"]).mean() > 0.99


@pytest.mark.parametrize("arch", ["vulkan", "cuda"])
def test_ensemble_of_impacts_matches_the_cpu(runs, arch):
    """The ensemble path (three impacts with different options in one structure, per-step launches
    over (case, row) on the GPU, serial cases spread over threads on the CPU) gives each case the
    CPU's history."""
    info, gpu = _backend(runs, arch)            # first: a GPU backend installed but not started fails
    cpu_info, cpu = _backend(runs, "cpu")
    assert info["ensemble_structures"] == cpu_info["ensemble_structures"] == 1
    for k in range(cpu_info["ensemble_cases"]):
        assert np.array_equal(cpu[f"ens{k}_t"], gpu[f"ens{k}_t"])
        assert cpu[f"ens{k}_broken"][-1] > 0 and cpu[f"ens{k}_plastic"][-1] > 0
        assert np.abs(cpu[f"ens{k}_broken"] - gpu[f"ens{k}_broken"]).max() <= 1
        for key in (f"ens{k}_vz", f"ens{k}_plastic", f"ens{k}_w"):
            assert _rel(cpu[key], gpu[key]) <= BALL_RTOL, (key, _rel(cpu[key], gpu[key]))


@pytest.mark.parametrize("arch", ["vulkan", "cuda"])
def test_plastic_twisting_impact_matches_the_cpu(runs, arch):
    """The three readings of the paper together (sphere masses, failed elements vanishing, plastic
    twisting joints: their own structure) give the CPU's history on the GPU path."""
    info, gpu = _backend(runs, arch)            # first: a GPU backend installed but not started fails
    cpu_info, cpu = _backend(runs, "cpu")
    assert info["twist_stepping"] == "per_step" and cpu_info["twist_stepping"] == "fused"
    assert np.array_equal(cpu["tw_t"], gpu["tw_t"])
    assert cpu["tw_broken"][-1] > 0 and np.abs(cpu["tw_theta_p_twist"]).max() > 0
    assert np.abs(cpu["tw_broken"] - gpu["tw_broken"]).max() <= 1
    for key in ("tw_vz", "tw_w", "tw_theta_p_twist", "tw_plastic", "tw_fracture"):
        assert _rel(cpu[key], gpu[key]) <= BALL_RTOL, (key, _rel(cpu[key], gpu[key]))
    assert np.abs(cpu["tw_error"] - gpu["tw_error"]).max() <= BALL_RTOL


@pytest.mark.parametrize("arch", ["vulkan", "cuda"])
def test_von_karman_impact_matches_the_cpu(runs, arch):
    """Von Karman kinematics with the layered section points, surface-strain fracture and the 3D
    contact (Table 1 at 400 m/s) give the CPU's history on the GPU path."""
    info, gpu = _backend(runs, arch)            # first: a GPU backend installed but not started fails
    cpu_info, cpu = _backend(runs, "cpu")
    assert info["vk_stepping"] == "per_step" and cpu_info["vk_stepping"] == "fused"
    assert np.array_equal(cpu["vk_t"], gpu["vk_t"])
    assert cpu["vk_broken"][-1] > 0 and cpu["vk_plastic"][-1] > 0 and cpu["vk_membrane"].max() > 0
    assert np.abs(cpu["vk_broken"] - gpu["vk_broken"]).max() <= 1
    for key in ("vk_vz", "vk_w", "vk_u", "vk_theta_p_x", "vk_plastic", "vk_membrane", "vk_fracture"):
        assert _rel(cpu[key], gpu[key]) <= BALL_RTOL, (key, _rel(cpu[key], gpu[key]))
    assert np.abs(cpu["vk_error"] - gpu["vk_error"]).max() <= BALL_RTOL


@pytest.mark.parametrize("arch", ["vulkan", "cuda"])
def test_von_karman_resultant_links_match_the_cpu(runs, arch):
    """Von Karman with resultant links (the paper's joints beside axial links that yield in N and
    are cut at broken joints), Table 1 at 400 m/s: the CPU's history on the GPU path."""
    info, gpu = _backend(runs, arch)            # first: a GPU backend installed but not started fails
    cpu_info, cpu = _backend(runs, "cpu")
    assert info["vr_stepping"] == "per_step" and cpu_info["vr_stepping"] == "fused"
    assert np.array_equal(cpu["vr_t"], gpu["vr_t"])
    assert cpu["vr_broken"][-1] > 0 and cpu["vr_plastic"][-1] > 0 and np.abs(cpu["vr_eps_p_x"]).max() > 0
    assert (cpu["vr_weight_x"] < 1).any()
    assert np.abs(cpu["vr_broken"] - gpu["vr_broken"]).max() <= 1
    for key in ("vr_vz", "vr_w", "vr_u", "vr_eps_p_x", "vr_plastic", "vr_fracture"):
        assert _rel(cpu[key], gpu[key]) <= BALL_RTOL, (key, _rel(cpu[key], gpu[key]))
    assert np.abs(cpu["vr_error"] - gpu["vr_error"]).max() <= BALL_RTOL


@pytest.mark.parametrize("arch", ["vulkan", "cuda"])
def test_plane_stress_plate_with_sliding_edges_matches_the_cpu(runs, arch):
    """The membrane's Poisson coupling and the sliding edges (elastic von Karman plate, nu = 0.3,
    pressure, a rough in-plane start) give the CPU's state on the GPU path. (Written when the node
    update read slopes from the deflections it was updating: the rows raced on the GPU, w differed
    by 84 %.)"""
    info, gpu = _backend(runs, arch)
    cpu_info, cpu = _backend(runs, "cpu")
    assert cpu["nu_membrane"].max() > 0 and np.max(np.abs(cpu["nu_v"][0, 1:-1])) > 0   # the x edges slide
    for key in ("nu_w", "nu_u", "nu_v", "nu_Nx", "nu_membrane"):
        assert _rel(cpu[key], gpu[key]) <= BALL_RTOL, (key, _rel(cpu[key], gpu[key]))
    assert np.abs(cpu["nu_error"]).max() < 2e-4 and np.abs(cpu["nu_error"] - gpu["nu_error"]).max() <= BALL_RTOL


@pytest.mark.parametrize("arch", ["vulkan", "cuda"])
def test_hardening_rate_dependent_fibres_match_the_cpu(runs, arch):
    """Power-law hardening (each fibre's accumulated plastic strain) and the Cowper-Symonds return
    map (a Newton iteration per flowing fibre) give the CPU's state on the GPU path."""
    info, gpu = _backend(runs, arch)
    cpu_info, cpu = _backend(runs, "cpu")
    assert cpu["hr_plastic"][-1] > 0 and cpu["hr_membrane"].max() > 0
    for key in ("hr_w", "hr_u", "hr_plastic", "hr_membrane"):
        assert _rel(cpu[key], gpu[key]) <= BALL_RTOL, (key, _rel(cpu[key], gpu[key]))
    assert np.abs(cpu["hr_error"]).max() < 1e-5 and np.abs(cpu["hr_error"] - gpu["hr_error"]).max() <= BALL_RTOL


@pytest.mark.parametrize("arch", ["vulkan", "cuda"])
def test_the_fibre_laws_along_a_path_match_the_cpu(runs, arch):
    """section_path on the GPU path, each hardening and rate law: the same resultants and plastic
    work. (One launch for the whole path ran into lavapipe's limit of 65 535 iterations of a loop in
    one invocation: entries past it were wrong. section_path now launches 32 entries at a time.)"""
    info, gpu = _backend(runs, arch)
    cpu_info, cpu = _backend(runs, "cpu")
    for name in ("lin", "pow", "rate", "both"):
        assert cpu[f"sp_{name}_plastic_work"][-1] > 0
        for key in ("N", "M", "plastic_work"):
            k = f"sp_{name}_{key}"
            assert _rel(cpu[k], gpu[k]) <= LINEAR_RTOL, (k, _rel(cpu[k], gpu[k]))


@pytest.mark.parametrize("arch", ["vulkan", "cuda"])
def test_von_mises_impact_matches_the_cpu(runs, arch):
    """The plane-stress von Mises points (their two passes: points, then the gather into links,
    cells and joints), hardening's Newton return and fracture on the surface strain
    give the CPU's history on the GPU path."""
    info, gpu = _backend(runs, arch)
    cpu_info, cpu = _backend(runs, "cpu")
    assert np.array_equal(cpu["vm_t"], gpu["vm_t"])
    assert cpu["vm_broken"][-1] > 0 and cpu["vm_plastic"][-1] > 0 and cpu["vm_ps"].max() > 0
    assert np.abs(cpu["vm_broken"] - gpu["vm_broken"]).max() <= 1
    for key in ("vm_vz", "vm_w", "vm_u", "vm_ps", "vm_plastic", "vm_fracture"):
        assert _rel(cpu[key], gpu[key]) <= BALL_RTOL, (key, _rel(cpu[key], gpu[key]))
    assert np.abs(cpu["vm_error"] - gpu["vm_error"]).max() <= BALL_RTOL


@pytest.mark.parametrize("arch", ["vulkan", "cuda"])
def test_fracture_over_a_length_matches_the_cpu(runs, arch):
    """The joints' strains averaged over a length (Material.fracture_length: its three passes, the
    blocks they skip), Table 1 at 350 m/s: the CPU's history on the GPU path, the same joints broken."""
    info, gpu = _backend(runs, arch)            # first: a GPU backend installed but not started fails
    cpu_info, cpu = _backend(runs, "cpu")
    assert info["fl_stepping"] == "per_step" and cpu_info["fl_stepping"] == "fused"
    assert np.array_equal(cpu["fl_t"], gpu["fl_t"])
    assert cpu["fl_broken"][-1] > 0 and cpu["fl_nl_x"].max() > 0
    assert np.array_equal(cpu["fl_intact_x"], gpu["fl_intact_x"])
    assert np.abs(cpu["fl_broken"] - gpu["fl_broken"]).max() <= 1
    for key in ("fl_vz", "fl_w", "fl_nl_x", "fl_plastic", "fl_fracture"):
        assert _rel(cpu[key], gpu[key]) <= BALL_RTOL, (key, _rel(cpu[key], gpu[key]))
    assert np.abs(cpu["fl_error"] - gpu["fl_error"]).max() <= BALL_RTOL
