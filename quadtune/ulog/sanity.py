"""Impossible values in a ULog: timestamps relative to the start without overflow, and samples
no vehicle can produce, dropped with a count.

A logged value is impossible when it is beyond what the quantity can be on any PX4 vehicle:

==================  ==========================================================================
signal              kept when
==================  ==========================================================================
``q_att``, ``q_sp`` ``| |q| - 1 | <= 0.1`` (a rotation quaternion has norm 1); NaN rows kept
                    (PX4's "no setpoint")
``pos_ned_m``       every component ``|x| <= 1e7`` m (further than the Earth's radius)
``vel_ned_m_s``     every component ``|v| <= 1000`` m/s
``omega_frd_rad_s`` every component ``|w| <= 100`` rad/s (PX4's gyros end at 35)
``torque_sp_norm``, every component ``|u| <= 2`` (normalised: PX4 limits them to 1)
``thrust_sp_norm``
state signals       finite and within int32 (enumerations and flags)
==================  ==========================================================================
"""

from __future__ import annotations

import numpy as np

__all__ = ["seconds_since", "plausible"]

_BOUNDS = {
    "pos_ned_m": 1e7,
    "vel_ned_m_s": 1e3,
    "omega_frd_rad_s": 100.0,
    "torque_sp_norm": 2.0,
    "thrust_sp_norm": 2.0,
    "setpoint_pos_ned_m": 1e7,
}
_QUATERNIONS = frozenset({"q_att", "q_sp"})
_NORM_TOLERANCE = 0.1


def seconds_since(timestamps_us: np.ndarray, start_us: int) -> np.ndarray:
    """uint64 microsecond stamps as float seconds since ``start_us``, for any uint64 start.

    Differences are taken in uint64 on the side where they are positive, so neither a start
    >= 2**63 nor a stamp before the start overflows; exact to the microsecond below 2**53 us.
    """
    ts = np.asarray(timestamps_us).astype(np.uint64, copy=False)
    start = np.uint64(int(start_us) % (1 << 64))
    after = ts >= start
    with np.errstate(over="ignore"):  # each branch is computed everywhere, used where valid
        ahead = (ts - start).astype(np.float64)
        behind = (start - ts).astype(np.float64)
    return np.where(after, ahead, -behind) / 1e6


def plausible(name: str, values: np.ndarray) -> np.ndarray:
    """Keep-mask (N,) of the samples of signal ``name`` that are possible (module docstring)."""
    if len(values) == 0:
        return np.ones(0, dtype=bool)
    v = values.reshape(len(values), -1)
    with np.errstate(all="ignore"):
        if name in _QUATERNIONS:
            norm = np.sqrt(np.sum(v * v, axis=1))
            return np.isnan(v).any(axis=1) | (np.abs(norm - 1.0) <= _NORM_TOLERANCE)
        bound = _BOUNDS.get(name)
        if bound is not None:  # NaN means "not set" in setpoints: kept, inf is not
            return ~(np.abs(v) > bound).any(axis=1)
        if v.dtype.kind == "f":  # a state signal
            return (np.isfinite(v) & (np.abs(v) <= 2**31 - 1)).all(axis=1)
    return np.ones(len(v), dtype=bool)
