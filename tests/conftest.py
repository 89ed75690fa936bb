"""Shared test set-up: one Taichi initialisation (CPU, float64) with the offline kernel cache in a
writable folder, so the suite compiles each kernel once."""
import os
import pathlib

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
