"""Elementwise math backends shared by every law and model.

Every law in this project is written once, component by component (``phi``, ``theta``, ``psi`` as
separate values), using Python's arithmetic operators plus the functions of one backend object:

* ``SCALAR`` works on plain floats with the ``math`` module. A single simulation or a ROS node uses it:
  on one value, ``math`` is about ten times faster than NumPy.
* ``ARRAY`` works on NumPy arrays of any shape, so the same law code steps a whole Monte Carlo batch at
  once (every value carries a trailing batch axis).

Keeping one law source for both paths is the point: the node, the oracle simulator and the batch
simulator cannot drift apart.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np


def _sign_scalar(v: float) -> float:
    # sgn(0) = 0, as in the paper's sig^a(v) = |v|^a sgn(v); math.copysign would give +-1 at 0.
    return 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)


def _clip_scalar(v: float, lo: float, hi: float) -> float:
    return lo if v < lo else (hi if v > hi else v)


def _where_scalar(cond: bool, a: float, b: float) -> float:
    return a if cond else b


def _sig_scalar(v: float, a: float) -> float:
    """sig^a(v) = |v|^a sgn(v)."""
    if v > 0.0:
        return v**a
    if v < 0.0:
        return -((-v) ** a)
    return 0.0


def _sat_scalar(v: float) -> float:
    return 1.0 if v > 1.0 else (-1.0 if v < -1.0 else v)


def _wrap_scalar(a: float) -> float:
    """Angle wrapped to [-pi, pi]."""
    return math.remainder(a, 2.0 * math.pi)


def _wrap_array(a):
    return np.remainder(a + np.pi, 2.0 * np.pi) - np.pi


def _sig_array(v, a):
    if isinstance(a, float) and a > 0.0:
        # |v|^a with v's sign in one pass instead of sign() and a product (0^a = 0 for a > 0, so 0 stays 0):
        # the same values; the batch spends much of its time here (every sliding surface).
        return np.copysign(np.abs(v) ** a, v)
    return np.abs(v) ** a * np.sign(v)


def _clip_array(v, lo, hi):
    # np.clip's values (NaN stays NaN) at a third of its cost on the batch's (B,) arrays: np.clip goes
    # through several Python-level wrappers per call.
    return np.minimum(np.maximum(v, lo), hi)


def stack_rows(values, shape=None) -> np.ndarray:
    """Batch values as one (len(values), *shape) array. ``np.array`` of arrays of one shape is the fast path (an
    eighth of ``np.stack``'s cost on the batch's (B,) arrays, where this runs every tick); otherwise every value
    is broadcast to ``shape`` (default: the values' common shape), so a number given for every member (a law's
    constant output, a reference value) becomes a row."""
    try:
        rows = np.array(values)
    except ValueError:  # values of unequal shapes
        rows = None
    if rows is None or (shape is not None and rows.shape[1:] != tuple(shape)):
        shape = np.broadcast_shapes(*(np.shape(v) for v in values)) if shape is None else shape
        rows = np.stack([np.broadcast_to(v, shape) for v in values])
    return rows


SCALAR = SimpleNamespace(
    name="scalar",
    sqrt=math.sqrt,
    sin=math.sin,
    cos=math.cos,
    tan=math.tan,
    atan=math.atan,
    atan2=math.atan2,
    asin=math.asin,
    exp=math.exp,
    log=math.log,
    tanh=math.tanh,
    hypot=math.hypot,
    sign=_sign_scalar,
    clip=_clip_scalar,
    where=_where_scalar,
    minimum=min,
    maximum=max,
    sig=_sig_scalar,
    sat=_sat_scalar,
    wrap=_wrap_scalar,
    isfinite=math.isfinite,
)

ARRAY = SimpleNamespace(
    name="array",
    sqrt=np.sqrt,
    sin=np.sin,
    cos=np.cos,
    tan=np.tan,
    atan=np.arctan,
    atan2=np.arctan2,
    asin=np.arcsin,
    exp=np.exp,
    log=np.log,
    tanh=np.tanh,
    hypot=np.hypot,
    sign=np.sign,
    clip=_clip_array,
    where=np.where,
    minimum=np.minimum,
    maximum=np.maximum,
    sig=_sig_array,
    sat=lambda v: _clip_array(v, -1.0, 1.0),
    wrap=_wrap_array,
    isfinite=np.isfinite,
)


def backend(name: str) -> SimpleNamespace:
    """Return the backend called ``name`` ("scalar" or "array")."""
    if name == "scalar":
        return SCALAR
    if name == "array":
        return ARRAY
    raise ValueError(f"unknown math backend {name!r}: expected 'scalar' or 'array'")
