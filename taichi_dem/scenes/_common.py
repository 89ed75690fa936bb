"""Shared plumbing of the scenes: command-line options, output folders, figures."""
from __future__ import annotations

import argparse
import logging
from pathlib import Path

log = logging.getLogger("taichi_dem")


def parser(name: str, description: str, default_out: str, default_frames: int) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=name, description=description)
    p.add_argument("--out", default=default_out, help=f"output folder (default: {default_out})")
    p.add_argument("--frames", type=int, default=default_frames,
                   help=f"VTU frames per run, 0 for none (default: {default_frames})")
    p.add_argument("--arch", default="cpu", help="Taichi backend: cpu, gpu, cuda, vulkan, metal (default: cpu)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--keep", action="store_true",
                   help="refuse to replace an earlier run's files in --out (default: replace them)")
    return p


def out_dir(path, keep: bool = False) -> Path:
    """Prepare a scene's folder; a scene replaces its own earlier files unless keep=True."""
    from ..export import prepare_out_dir

    return prepare_out_dir(path, overwrite=not keep)


def output_path(folder: Path, name: str) -> Path:
    from ..export import register_output

    return register_output(folder, name)


def save_figure(fig, folder: Path, name: str) -> Path:
    """Save a matplotlib figure atomically as folder/name and close it."""
    import matplotlib.pyplot as plt

    from ..export import atomic_path

    path = output_path(folder, name)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, bbox_inches="tight")
    plt.close(fig)
    log.info("wrote %s", path)
    return path


def pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def max_rel_error(num, ref) -> float:
    """max |num - ref| / max |ref|: the error measure of the paper's comparison figures."""
    import numpy as np

    return float(np.max(np.abs(np.asarray(num) - np.asarray(ref))) / np.max(np.abs(ref)))
