"""Shared test set-up: one Taichi initialisation (CPU, float64) with the offline kernel cache in a
writable folder, so the suite compiles each kernel once."""
import functools
import importlib.util
import os
import pathlib
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
os.environ.setdefault("TAICHI_DEM_CACHE", str(ROOT / ".taichi_cache"))


@pytest.fixture(scope="session", autouse=True)
def taichi_cpu():
    import taichi_dem as td

    return td.init("cpu")


@pytest.fixture
def sim_factory():
    """Build Simulations and free their fields after the test."""
    import taichi_dem as td

    made = []

    def make(*args, **kwargs):
        sim = td.Simulation(*args, **kwargs)
        made.append(sim)
        return sim

    yield make
    for sim in made:
        sim.close()


@pytest.fixture(scope="session")
def study():
    """study(name): the script scenarios/<name>.py as a module (loaded once)."""
    @functools.lru_cache(maxsize=None)
    def load(name):
        path = ROOT / "scenarios" / f"{name}.py"
        known = sys.modules.get(name)
        if known is not None and getattr(known, "__file__", None) == str(path):
            return known
        spec = importlib.util.spec_from_file_location(name, path)
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod     # dataclasses (scipy_baseline.Assembled) look their module up there
        spec.loader.exec_module(mod)
        return mod

    return load
