"""Checkpoint and restart: :meth:`Simulation.save` / :meth:`Ensemble.save` write a run's state to
one file, :func:`load` brings it back, and the run continues bit for bit as if it had never
stopped (on the same backend and stepping).

The file is a NumPy ``.npz`` archive (``numpy.load`` opens it; nothing in it is pickled):

- ``format``: the string "taichi_dem checkpoint"; ``version``: 1.
- ``spec``: JSON text. ``kind`` ("Simulation" or "Ensemble"), ``stepping`` (the one each case ran
  with), ``precision`` (f64 or f32), ``arch`` (the backend that wrote it) and ``cases``: per case
  its definition (``plate`` with its ``material``, ``loads``, ``ball``, the time-step and model
  options, under the names of :class:`~taichi_dem.Case`) and its progress (``step``, ``dt``,
  ``critical_dt``, ``started``, ``energy_reference``, ``energy_scale``). Floats are written
  exactly (shortest round-trip form).
- ``case<k>/initial_deflection``, ``case<k>/initial_velocity`` (and ``initial_u``,
  ``initial_v`` in von Karman mode): the initial fields on the grid [m, m/s], shape (nx, ny).
- ``case<k>/state/<field>``: the state of case k after its last step, one array per field, on the
  grid (nx, ny) (cell fields use their first (nx - 1, ny - 1) entries; the section fields of the
  links carry a last axis), stored as float64 (the fracture flags as exact 0/1):
  ``w``, ``v`` (deflection [m] and leapfrog velocity [m/s] at t - dt/2), ``mx``, ``my``, ``mt``
  (joint moments last applied), ``thp_*``, ``thb_*`` (plastic and furthest backbone angles),
  ``intact_*``, ``failed``, ``ux``, ``vux``, ``uy``, ``vuy`` (von Karman) and the rest of the
  fields the case's physics carries.
- ``case<k>/case_state``: the energy ledger's accumulators, the ball's centre, leapfrog velocity
  and contact force, the step count and the first non-finite step.

A load given as a Python callable cannot be written (the file must open without the script that
made it): give its history as a table of (t, value) rows instead.
"""
from __future__ import annotations

import json
import os
import tempfile
import warnings

import numpy as np

FORMAT = "taichi_dem checkpoint"
VERSION = 1


# ---------------------------------------------------------------------- case definitions
def _history(name, h):
    if isinstance(h, float):
        return h
    if callable(h):
        raise ValueError(f"{name} is a Python callable, which a checkpoint cannot hold (the file must open "
                         f"without the script that made it); give the history as a table of (t, value) rows")
    return {"table": np.asarray(h, dtype=float).tolist()}


def _unhistory(h):
    return np.array(h["table"], dtype=float) if isinstance(h, dict) else float(h)


def case_spec(case, k: int) -> tuple:
    """(JSON-able definition, arrays) of a :class:`Case`; refuses what a file cannot hold."""
    from dataclasses import asdict

    p = case.plate
    loads = []
    for l, ld in enumerate(case.loads):
        loads.append({"type": "PointLoad", "at": list(ld.at), "force": _history(f"case {k}: loads[{l}].force", ld.force)})
    if case.pressure is not None:
        loads.append({"type": "PressureLoad",
                      "pressure": _history(f"case {k}: the PressureLoad's pressure", case.pressure.pressure)})
    spec = {
        "plate": {"size": list(p.size), "shape": list(p.shape), "thickness": p.thickness,
                  "material": p.material.to_dict(), "edges": dict(p.edges),
                  "inplane": dict(p.inplane) if p.inplane is not None else None},
        "loads": loads,
        "ball": None if case.ball is None else {key: (list(v) if isinstance(v, tuple) else v)
                                                for key, v in asdict(case.ball).items()},
        "dt": case.dt, "safety": case.safety, "allow_unstable": case.allow_unstable,
        "fracture_mode": case.fracture_mode, "kinematics": case.kinematics, "element_mass": case.element_mass,
        "failed_elements": case.failed_elements, "twisting": case.twisting, "section": case.section,
    }
    arrays = {"initial_deflection": case.w0, "initial_velocity": case.v0}
    if case.kinematics == "von_karman":
        arrays["initial_u"] = case.u0
        if not p.is_beam:
            arrays["initial_v"] = case.uv0
    return spec, arrays


def case_from_spec(spec: dict, arrays: dict):
    """The :class:`Case` a :func:`case_spec` describes."""
    from ..model.ball import RigidBall
    from ..model.case import Case
    from ..model.loads import PointLoad, PressureLoad
    from ..model.material import Material
    from ..model.plate import Plate

    ps = spec["plate"]
    plate = Plate(size=tuple(ps["size"]), shape=tuple(ps["shape"]), thickness=ps["thickness"],
                  material=Material.from_dict(ps["material"]), edges=ps["edges"], inplane=ps["inplane"])
    loads = []
    for ld in spec["loads"]:
        if ld["type"] == "PointLoad":
            loads.append(PointLoad(at=tuple(ld["at"]), force=_unhistory(ld["force"])))
        else:
            loads.append(PressureLoad(pressure=_unhistory(ld["pressure"])))
    ball = None
    if spec["ball"] is not None:
        b = dict(spec["ball"])
        b["center"], b["velocity"] = tuple(b["center"]), tuple(b["velocity"])
        ball = RigidBall(**b)
    extra = {}
    if spec["kinematics"] == "von_karman":
        extra["initial_u"] = arrays["initial_u"]
        if "initial_v" in arrays:
            extra["initial_v"] = arrays["initial_v"]
    return Case(plate, loads, ball, spec["dt"], safety=spec["safety"], allow_unstable=spec["allow_unstable"],
                fracture_mode=spec["fracture_mode"], initial_deflection=arrays["initial_deflection"],
                initial_velocity=arrays["initial_velocity"], kinematics=spec["kinematics"],
                element_mass=spec["element_mass"], failed_elements=spec["failed_elements"],
                twisting=spec["twisting"], section=spec.get("section", "layered"), **extra)


# ---------------------------------------------------------------------- save / load
def _jsonable(v):
    if v is None or isinstance(v, (bool, str)):
        return v
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return float(v)
    return str(v)


def _result_arrays(k, res) -> tuple:
    """(JSON-able description, arrays) of a :class:`Result` (its snapshots are not kept)."""
    arrays = {f"case{k}/result/t": np.asarray(res.t, dtype=float)}
    for name, a in res.series.items():
        arrays[f"case{k}/result/series/{name}"] = np.asarray(a, dtype=float)
    for name, a in res.probes.items():
        arrays[f"case{k}/result/probes/{name}"] = np.asarray(a, dtype=float)
    if res.ball_position is not None:
        arrays[f"case{k}/result/ball_position"] = np.asarray(res.ball_position, dtype=float)
        arrays[f"case{k}/result/ball_velocity"] = np.asarray(res.ball_velocity, dtype=float)
    desc = {"series": list(res.series), "probes": list(res.probes), "ball": res.ball_position is not None,
            "info": {key: _jsonable(v) for key, v in res.info.items()}}
    return desc, arrays


def _result_of(k, desc, data):
    from .results import Result

    pre = f"case{k}/result/"
    return Result(t=data[pre + "t"], series={n: data[pre + "series/" + n] for n in desc["series"]},
                  probes={n: data[pre + "probes/" + n] for n in desc["probes"]},
                  ball_position=data[pre + "ball_position"] if desc["ball"] else None,
                  ball_velocity=data[pre + "ball_velocity"] if desc["ball"] else None, info=dict(desc["info"]))


def save(ens, path, kind: str = "Ensemble", results=None, extra=None) -> str:
    """Write the state of an :class:`Ensemble` (all its cases) to ``path`` (.npz, written whole or
    not at all). results: the cases' :class:`Result` so far (kept with the state, without their
    snapshots; None: none); extra: JSON-able facts of the caller's (a sweep's). Returns the path."""
    import taichi as ti

    from ..backend import current_arch

    path = os.fspath(path)
    if not path.endswith(".npz"):
        raise ValueError(f"path = {path!r}: a checkpoint is a NumPy .npz file; give a name ending in .npz")
    ens._check_open()
    specs, arrays = [], {}
    for k, case in enumerate(ens.cases):   # everything refused before anything is written
        spec, arr = case_spec(case, k)
        specs.append(spec)
        arrays.update({f"case{k}/{name}": np.asarray(a, dtype=float) for name, a in arr.items()})
    for k in range(len(ens.cases)):
        g, q = ens._where[k]
        st = g.states[q]
        specs[k].update(step=st.step_count, run_dt=st.dt, critical_dt=st.critical_dt, started=g.started,
                        energy_reference=st.e0, energy_scale=st.scale)
        if g.started:
            nodes, cstate = g.prog.save_state([g.slots[q]], g.structure.shape)
            for name, ch, width in g.prog.state_channels():
                a = nodes[0, ch:ch + width]
                arrays[f"case{k}/state/{name}"] = a[0] if width == 1 else np.moveaxis(a, 0, -1)
            arrays[f"case{k}/case_state"] = cstate[0]
        if results is not None and results[k] is not None:
            specs[k]["result"], arr = _result_arrays(k, results[k])
            arrays.update(arr)
    steppings = [ens._where[k][0].structure.stepping for k in range(len(ens.cases))]
    real = ti.lang.impl.get_runtime().default_fp
    header = {"kind": kind, "stepping": steppings, "precision": "f32" if real == ti.f32 else "f64",
              "arch": current_arch(), "cases": specs, "extra": extra}
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".checkpoint-", suffix=".npz", dir=folder)
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, format=np.array(FORMAT), version=np.array(VERSION), spec=np.array(json.dumps(header)),
                     **arrays)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise
    return path


def load(path, *, stepping: str | None = None):
    """The :class:`Simulation` or :class:`Ensemble` saved in ``path``, ready to continue where it
    stopped (bit for bit on the same backend and stepping). stepping: None keeps the one each
    case ran with where this backend has it (else "auto"), or "auto", "fused", "per_step"."""
    return load_run(path, stepping=stepping)[0]


def load_run(path, *, stepping: str | None = None, ensemble_cls=None) -> tuple:
    """(the Simulation or Ensemble, the cases' Results saved with it (None where none), the
    caller's extra facts) of a checkpoint. ensemble_cls: the Ensemble (sub)class to build."""
    from ..run.ensemble import Ensemble
    from ..run.simulation import Simulation

    if stepping not in (None, "auto", "fused", "per_step"):
        raise ValueError(f"stepping = {stepping!r}; allowed: None (as saved), 'auto', 'fused', 'per_step'")
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise FileNotFoundError(f"checkpoint {path!r} does not exist")
    with np.load(path, allow_pickle=False) as z:
        if "format" not in z.files or str(z["format"]) != FORMAT:
            raise ValueError(f"{path!r} is not a taichi_dem checkpoint (no 'format' entry {FORMAT!r})")
        version = int(z["version"])
        if version != VERSION:
            raise ValueError(f"{path!r} is a checkpoint of format version {version}; this taichi_dem reads "
                             f"version {VERSION}")
        header = json.loads(str(z["spec"]))
        data = {name: z[name] for name in z.files}
    import taichi as ti

    from ..backend import ensure_initialized

    ensure_initialized()
    here = "f32" if ti.lang.impl.get_runtime().default_fp == ti.f32 else "f64"
    if header.get("precision", "f64") != here:
        warnings.warn(f"{path!r} was written by a run in {header['precision']}; this process runs in {here}, so "
                      f"the run continues from the saved state but not bit for bit (td.init(default_fp=ti.f32) "
                      f"runs in f32)", RuntimeWarning, stacklevel=2)
    cases, specs = [], header["cases"]
    for k, spec in enumerate(specs):
        arr = {name.split("/", 1)[1]: a for name, a in data.items() if name.startswith(f"case{k}/")
               and name.count("/") == 1}
        cases.append(case_from_spec(spec, arr))
    ens = Ensemble.__new__(ensemble_cls or Ensemble)
    ens._build(cases, stepping, kept=header["stepping"])
    try:
        for g in ens._groups:
            idx = [k for k in range(len(cases)) if ens._where[k][0] is g]
            g.restore([specs[k] for k in idx],
                      [{name.split("/", 2)[2]: a for name, a in data.items() if name.startswith(f"case{k}/state/")}
                       for k in idx],
                      [data.get(f"case{k}/case_state") for k in idx])
    except BaseException:
        ens.close()
        raise
    results = [_result_of(k, spec["result"], data) if "result" in spec else None for k, spec in enumerate(specs)]
    obj = Simulation._of_ensemble(ens) if header["kind"] == "Simulation" else ens
    return obj, results, header.get("extra")
