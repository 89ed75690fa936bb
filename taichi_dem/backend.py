"""Backend selection: a thin wrapper around ``ti.init`` that always uses float64.

Importing taichi_dem never initialises Taichi; call :func:`init` (or let the first
:class:`~taichi_dem.Simulation` call it with the CPU backend).
"""
from __future__ import annotations

import logging
import os
import warnings

log = logging.getLogger("taichi_dem")

ARCHS = ("cpu", "gpu", "cuda", "vulkan", "metal", "opengl")
_state = {"arch": None, "requested": None}


def _ti_arch(ti, name):
    return {"cpu": ti.cpu, "gpu": ti.gpu, "cuda": ti.cuda, "vulkan": ti.vulkan,
            "metal": ti.metal, "opengl": ti.opengl}[name]


def init(arch: str = "cpu", *, debug: bool = False, cache_dir: str | None = None, **kwargs) -> str:
    """Initialise Taichi with ``default_fp=ti.f64`` and return the backend actually in use.

    arch: "cpu", "gpu" (any GPU backend Taichi finds), "cuda", "vulkan", "metal" or "opengl".
    A GPU that is not available falls back to the CPU with a warning. Calling init again with
    the same arch is harmless (nothing happens); a different arch re-initialises Taichi, which
    invalidates Simulations built before.
    The offline kernel cache lives in ``cache_dir`` (default: $TAICHI_DEM_CACHE or Taichi's own).
    """
    if not isinstance(arch, str) or arch.lower() not in ARCHS:
        raise ValueError(f"arch must be one of {list(ARCHS)}, got {arch!r}")
    arch = arch.lower()
    if _state["requested"] == arch and _state["arch"] is not None:
        return _state["arch"]
    import taichi as ti

    cache = cache_dir or os.environ.get("TAICHI_DEM_CACHE")
    opts = dict(default_fp=ti.f64, default_ip=ti.i32, offline_cache=True, debug=debug,
                log_level=ti.WARN)
    if cache:
        os.makedirs(cache, exist_ok=True)
        opts["offline_cache_file_path"] = cache
    opts.update(kwargs)
    if _state["arch"] is not None:
        log.warning("re-initialising Taichi for arch=%s: Simulations built before are no longer usable", arch)
    ti.init(arch=_ti_arch(ti, arch), **opts)
    used = str(ti.lang.impl.current_cfg().arch).split(".")[-1]
    used = {"x64": "cpu", "arm64": "cpu"}.get(used, used)
    if arch not in ("cpu",) and used == "cpu":
        warnings.warn(f"taichi_dem.init(arch={arch!r}): no such GPU backend is available here; "
                      f"running on the CPU instead", RuntimeWarning, stacklevel=2)
    _state["arch"] = used
    _state["requested"] = arch
    log.info("Taichi initialised: requested %s, running on %s (float64)", arch, used)
    return used


def current_arch() -> str | None:
    """The backend in use, or None before :func:`init`."""
    return _state["arch"]


def ensure_initialized() -> str:
    if _state["arch"] is None:
        return init("cpu")
    return _state["arch"]
