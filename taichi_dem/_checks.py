"""Input validation helpers: every error names the parameter, the value and what is allowed."""
from __future__ import annotations

import math
import numbers


def _fmt(value):
    return repr(value)


def require_real(name: str, value, *, positive: bool = False, nonnegative: bool = False,
                 low=None, high=None, low_open: bool = False, high_open: bool = False) -> float:
    """Return ``value`` as float after checking type, finiteness and range; raise otherwise."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {_fmt(value)} of type {type(value).__name__}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {_fmt(value)}")
    if positive and not v > 0.0:
        raise ValueError(f"{name} must be > 0, got {_fmt(value)}")
    if nonnegative and not v >= 0.0:
        raise ValueError(f"{name} must be >= 0, got {_fmt(value)}")
    if low is not None and (v <= low if low_open else v < low):
        raise ValueError(f"{name} must be {'>' if low_open else '>='} {low}, got {_fmt(value)}")
    if high is not None and (v >= high if high_open else v > high):
        raise ValueError(f"{name} must be {'<' if high_open else '<='} {high}, got {_fmt(value)}")
    return v


def require_int(name: str, value, *, low=None) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer, got {_fmt(value)} of type {type(value).__name__}")
    v = int(value)
    if low is not None and v < low:
        raise ValueError(f"{name} must be an integer >= {low}, got {_fmt(value)}")
    return v


def require_vector(name: str, value, length: int) -> tuple:
    try:
        items = tuple(value)
    except TypeError:
        raise TypeError(f"{name} must be a sequence of {length} real numbers, got {_fmt(value)}") from None
    if len(items) != length:
        raise ValueError(f"{name} must have {length} components, got {len(items)}: {_fmt(value)}")
    return tuple(require_real(f"{name}[{k}]", x) for k, x in enumerate(items))
