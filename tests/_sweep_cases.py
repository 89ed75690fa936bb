"""Cases for the sweep tests, importable by Dask workers (the tests put this folder on their
PYTHONPATH): a tiny real impact, and a synthetic ensemble whose ballistic limit is known."""
import os
import time

import numpy as np

import taichi_dem as td
from taichi_dem.io.results import Result

SS = {e: "simply_supported" for e in ("x0", "x1", "y0", "y1")}

# synthetic truth: perforation above V_BL, residual speed A (v^P - V_BL^P)^(1/P)
V_BL, A, P = 237.3, 0.8, 2.5


def tiny_case(speed, offset_x=0.0, yield_stress=300e6, fracture_strain=0.05, dt=1e-6):
    """A 7 x 7 breakable plate (6 cm, 3 mm) hit at its centre by a 5 g ball. The fixed dt lets
    every case share the compiled kernels."""
    mat = td.Material(young=70e9, density=2700.0, yield_stress=yield_stress, fracture_strain=fracture_strain)
    plate = td.Plate(size=(0.06, 0.06), shape=(7, 7), thickness=0.003, material=mat, edges=SS)
    r_e = 0.5 * plate.dx
    ball = td.RigidBall(radius=0.005, mass=0.005, center=(0.03 + offset_x, 0.03, 0.005 + r_e + 1e-4),
                        velocity=(0.0, 0.0, -float(speed)))
    return td.Case(plate, ball=ball, dt=dt)


def synthetic_case(speed, tag=0):
    """A real (valid, cheap to build) Case whose speed the SyntheticEnsemble reads; ``tag`` only
    makes rows distinct. A negative speed is an invalid case (the ball would start moving away:
    refused here like a Case refuses bad input)."""
    if speed < 0:
        raise ValueError(f"speed = {speed!r} must be >= 0")
    return tiny_case(speed)


def residual(v, v_bl=V_BL):
    v = np.asarray(v, float)
    return np.where(v > v_bl, A * np.maximum(v**P - v_bl**P, 0.0) ** (1.0 / P), 0.0)


class SyntheticEnsemble:
    """The Ensemble interface, no Taichi: a ball perforates iff its speed exceeds V_BL (times
    sqrt(yield stress / YS_REF) when YS_REF is set); a ball at exactly 999 m/s "blows up"
    (InstabilityError) at any step, one at exactly 998 m/s at a step above a quarter of 1 us (the
    tiny case's), with BLOW_AT set one at 997 m/s in a run past BLOW_AT: like td.Ensemble, the others finish and the error carries their Results, and a
    case that blew up is not finite in later runs. DELAY (or $SWEEP_TEST_DELAY) seconds of sleep per case. With DECIDE_T0
    set, a ball is decided only from t = decide_time(v) on, "embedded" (in contact, moving down)
    before. Each Result's info["calls"]: how many runs this ensemble has made."""

    launched = []
    YS_REF = None
    DELAY = None
    DECIDE_T0 = None
    BLOW_AT = None
    BLOW_AT_FULL_STEP = ()   # speeds that blow up at the tiny case's 1 us step, stable at half of it

    def __init__(self, cases):
        self.cases = list(cases)
        self.now = 0.0          # run() continues from the time reached, like td.Ensemble
        self.calls = 0
        type(self).launched.append(len(self.cases))

    def run(self, t_end, probes=None, samples=None, stop=None):
        delay = self.DELAY if self.DELAY is not None else float(os.environ.get("SWEEP_TEST_DELAY", "0"))
        time.sleep(delay * len(self.cases))
        t0, self.now = self.now, t_end
        self.calls += 1
        out, errors = [], []
        for c in self.cases:
            v = -c.ball.velocity[2]
            err = None
            if v == 999.0:
                err = td.InstabilityError("synthetic blow-up at 999 m/s", step=10, time=1e-6)
            if v == 997.0 and self.BLOW_AT is not None and t_end > self.BLOW_AT:
                err = td.InstabilityError(f"synthetic blow-up at 997 m/s past {self.BLOW_AT:g} s", step=10, time=t_end)
            if any(abs(v - u) < 1e-9 for u in self.BLOW_AT_FULL_STEP) and c.dt > 0.5e-6 * (1.0 + 1e-12):
                err = td.InstabilityError(f"synthetic blow-up at {v:g} m/s, dt = {c.dt:g} s", step=10, time=1e-6)
            if v == 998.0 and c.dt > 0.25e-6 * (1.0 + 1e-12):
                err = td.InstabilityError(f"synthetic blow-up at 998 m/s, dt = {c.dt:g} s", step=10, time=1e-6)
            errors.append(err)
            if err is not None:
                out.append(None)
                continue
            v_bl = V_BL if self.YS_REF is None else V_BL * (c.plate.material.yield_stress / self.YS_REF) ** 0.5
            vr = float(residual(v, v_bl))
            through = v > v_bl
            z = -0.05 if through else 0.01
            vz = -vr if through else 0.1 * v
            force = 0.0
            if (self.DECIDE_T0 is not None and t_end < decide_time(v, self.DECIDE_T0, v_bl)) or v == 997.0:
                z, vz, force = 0.0, -1.0, 1.0       # still in the plate
            t = np.array([t0, t_end])
            series = {"kinetic_energy": np.array([0.5 * c.ball.mass * v**2, 0.5 * c.ball.mass * vz**2]),
                      "plastic_work": np.array([0.0, 1e-3 * v]), "broken_joints": np.array([0.0, 4.0 * through]),
                      "energy_error": np.array([0.0, 1e-4]), "contact_force": np.array([0.0, force]),
                      "fracture_energy": np.array([0.0, 1e-4 * through])}
            out.append(Result(t=t, probes={}, series=series,
                              ball_position=np.array([c.ball.center, (c.ball.center[0], c.ball.center[1], z)]),
                              ball_velocity=np.array([c.ball.velocity, (0.0, 0.0, vz)]),
                              info={"calls": self.calls, "dt": c.dt}))
        bad = [k for k, e in enumerate(errors) if e is not None]
        if bad:
            e = errors[bad[0]]
            raise td.InstabilityError(str(e), step=e.step, time=e.time, case=bad[0], results=out, errors=errors)
        return out

    def close(self):
        pass


def decide_time(v, t0, v_bl=V_BL):
    """When a synthetic ball at ``v`` is decided: t0 V_BL / |v - V_BL|, later the nearer v is to V_BL."""
    return t0 * v_bl / max(abs(v - v_bl), 1e-9)


class LateSyntheticEnsemble(SyntheticEnsemble):
    """Decided only from decide_time(v, 1e-5 s) on: 1 m/s from V_BL at 2.4 ms, 10 m/s at 0.24 ms."""

    DECIDE_T0 = 1e-5


class LateBlowingSyntheticEnsemble(LateSyntheticEnsemble):
    """LateSyntheticEnsemble, and a ball at 997 m/s stays embedded until it blows up in a run
    past 0.25 ms (in a continuation window of a 0.1 ms run)."""

    BLOW_AT = 2.5e-4


class SlowSyntheticEnsemble(SyntheticEnsemble):
    """0.25 s per case: long enough to kill a worker or the client mid-sweep."""

    DELAY = 0.25
