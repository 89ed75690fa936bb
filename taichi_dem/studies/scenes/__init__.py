"""The paper's scenes, shared by ``scenarios/*.py`` and the ``taichi-dem`` command line.

Each scene module has NAME, DESCRIPTION, DEFAULT_OUT, ``run(...) -> summary dict``,
``report(summary) -> str`` and ``main(argv)``.
"""
from importlib import import_module

SCENES = ("cantilever_step", "plate_step", "ball_impact", "ballistic_limit")


def get(name: str):
    """The scene module called ``name``."""
    if name not in SCENES:
        raise ValueError(f"unknown scene {name!r}; available: {list(SCENES)}")
    return import_module(f"{__name__}.{name}")
