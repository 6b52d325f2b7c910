"""Load the signals quadtune needs from a PX4 ULog of any version in the shared samples.

:func:`load_flight` reads only the topics analysis and trim use, picks the field variant each
PX4 version logs, converts uint64 timestamps to seconds since the header's start timestamp
without wrap-around, drops absurd and non-monotonic samples with a counted warning, and maps
pyulog's failures to :class:`~quadtune.core.errors.LogError` subclasses with one-line messages.

Signal conventions (all float64, cast exactly from the logged float32):

- ``pos_ned_m``, ``vel_ned_m_s``: ``vehicle_local_position`` x, y, z / vx, vy, vz (NED).
- ``q_att``, ``q_sp``: ``vehicle_attitude.q`` and ``vehicle_attitude_setpoint.q_d``, scalar
  first, FRD in NED (``q_d`` is NaN where old logs flag ``q_d_valid == 0``).
- ``omega_frd_rad_s``: ``vehicle_angular_velocity.xyz`` or, in old logs,
  ``vehicle_attitude.rollspeed/pitchspeed/yawspeed``.
- ``torque_sp_norm``: ``vehicle_torque_setpoint.xyz`` (>= v1.14) or
  ``actuator_controls_0.control[0..2]`` (<= v1.13); normalised, FRD.
- ``thrust_sp_norm``: normalised body-z thrust, **negative up** as PX4 logs it:
  ``vehicle_thrust_setpoint.xyz[2]``, else ``-actuator_controls_0.control[3]``, else
  ``vehicle_attitude_setpoint.thrust_body[2]``, else ``-vehicle_attitude_setpoint.thrust``.
- ``setpoint_pos_ned_m``: ``trajectory_setpoint`` position[0..2] (new) or x, y, z (old); if that
  topic is absent or never finite, ``vehicle_local_position_setpoint`` x, y, z.
- ``rates_sp_frd_rad_s``: ``vehicle_rates_setpoint`` roll, pitch, yaw (FRD body rates).
- ``motors_norm``: ``actuator_motors.control[0..3]``, each motor's thrust command in [0, 1].
- ``arming_state``, ``nav_state`` (``vehicle_status``) and ``landed``
  (``vehicle_land_detected``) are states held until their next message.
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import re
import struct
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from quadtune.core import frames
from quadtune.core.errors import CorruptLogError, LogError, MissingTopicError, NotAULogError
from quadtune.ulog.sanity import plausible, seconds_since

__all__ = ["Series", "FlightLog", "load_flight", "ANALYSIS_TOPICS", "POSITION_TOPIC"]

POSITION_TOPIC = "vehicle_local_position"
#: A simulator's true state in a local frame of its own (PX4 SIH, quadtune sitl).
TRUTH_TOPIC = "vehicle_local_position_groundtruth"

#: Every topic :func:`load_flight` may use.
ANALYSIS_TOPICS: tuple[str, ...] = (
    "vehicle_local_position",
    "vehicle_attitude",
    "vehicle_attitude_setpoint",
    "vehicle_angular_velocity",
    "vehicle_torque_setpoint",
    "vehicle_thrust_setpoint",
    "actuator_controls_0",
    "trajectory_setpoint",
    "vehicle_local_position_setpoint",
    "vehicle_status",
    "vehicle_land_detected",
    "hover_thrust_estimate",
    "vehicle_rates_setpoint",
    "actuator_motors",
    "trajectory_law",
    "battery_status",
    TRUTH_TOPIC,
)

#: Samples further than this outside the bulk of the log are absurd [s] (at least).
_ABSURD_MARGIN_S = 60.0


@dataclass(frozen=True)
class Series:
    """A sampled signal: ``t_s`` (N,) [s] since the log start timestamp, ``values`` (N, ...)."""

    t_s: np.ndarray
    values: np.ndarray
    source: str

    def __len__(self) -> int:
        return int(self.t_s.size)


@dataclass(frozen=True)
class FlightLog:
    """The signals of one ULog, with frame/unit names, and what was chosen to get them."""

    path: Path
    px4_version: str | None
    start_timestamp_us: int
    duration_s: float
    pos_ned_m: Series
    vel_ned_m_s: Series
    pos_xy_valid: Series | None
    q_att: Series | None
    q_sp: Series | None
    omega_frd_rad_s: Series | None
    torque_sp_norm: Series | None
    thrust_sp_norm: Series | None
    setpoint_pos_ned_m: Series | None
    arming_state: Series | None
    nav_state: Series | None
    landed: Series | None
    hover_thrust_est: Series | None
    instances: Mapping[str, tuple[int, tuple[int, ...]]]
    parameters: Mapping[str, float]
    truncated: bool
    corrupt: bool
    warnings: tuple[str, ...] = field(default=())
    rates_sp_frd_rad_s: Series | None = None
    motors_norm: Series | None = None
    written_by: str | None = None  # "quadtune 0.1.0" for logs quadtune wrote (no PX4 version)
    #: Samples PX4 itself flagged invalid (``valid == 0``), left out quietly: signal -> count.
    invalid_ignored: Mapping[str, int] = field(default_factory=dict)
    #: ``fly``'s own law topic: engaged (0/1) and v_ref [m/s] (None in other logs).
    law_engaged: Series | None = None
    law_v_ref_m_s: Series | None = None
    #: ``battery_status`` voltage_v [V] and warning (a state).
    battery_v: Series | None = None
    battery_warning: Series | None = None
    #: Parameters changed during the log: (t_s, name, value), in time order.
    parameter_changes: tuple[tuple[float, str, float], ...] = ()
    #: A simulator's true position and velocity (``vehicle_local_position_groundtruth``),
    #: already moved into the estimator's local frame by ``truth_origin_offset_m``: the north,
    #: east and down (m) from the estimator's origin (its ``ref_lat``/``ref_lon``/``ref_alt``)
    #: to the truth's (0, 0 horizontally when either has no finite origin: the frames are then
    #: taken as one; down NaN, so no true height, when the estimator's height is not global).
    truth_pos_ned_m: Series | None = None
    truth_vel_ned_m_s: Series | None = None
    truth_origin_offset_m: tuple[float, float, float] | None = None

    @property
    def sources(self) -> dict[str, str]:
        """Signal name -> the topic and fields it was read from."""
        out = {}
        for name in _SIGNALS:
            s = getattr(self, name)
            if s is not None:
                out[name] = s.source
        return out


_SIGNALS = (
    "pos_ned_m",
    "vel_ned_m_s",
    "pos_xy_valid",
    "q_att",
    "q_sp",
    "omega_frd_rad_s",
    "torque_sp_norm",
    "thrust_sp_norm",
    "setpoint_pos_ned_m",
    "arming_state",
    "nav_state",
    "landed",
    "hover_thrust_est",
    "rates_sp_frd_rad_s",
    "motors_norm",
    "law_engaged",
    "law_v_ref_m_s",
    "battery_v",
    "battery_warning",
    "truth_pos_ned_m",
    "truth_vel_ned_m_s",
)


#: How much of the file's end :func:`_tail_truncated` reads to find the last parsed message.
_TAIL_BYTES = 4 << 20


def _last_record_offset(tail: bytes, d: Any, unpack_types: dict[str, Any]) -> int:
    """Offset in ``tail`` of dataset ``d``'s last 'D' message, or -1 if not found."""
    ts = d.data.get("timestamp")
    if ts is None or ts.size == 0:
        return -1
    t_off = 0
    for f in d.field_data:
        if f.field_name == "timestamp":
            break
        if f.type_str not in unpack_types:
            return -1
        t_off += unpack_types[f.type_str][1]
    key = struct.pack("<Q", int(ts[-1]))
    ident = struct.pack("<BH", ord("D"), d.msg_id)
    end = len(tail)
    while True:
        pos = tail.rfind(key, 0, end)
        if pos < 0:
            return -1
        hdr = pos - t_off - 5
        if hdr >= 0 and tail[hdr + 2 : hdr + 5] == ident:
            return hdr
        end = pos + len(key) - 1


def _tail_truncated(path: Path, ulog: Any) -> bool:
    """True when the file ends inside a message.

    pyulog stops silently at a cut. From the last parsed data message (found by its header and
    timestamp near the end of the file) the message headers are walked to the end: a complete
    file ends exactly on a message boundary.
    """
    from pyulog import ULog

    size = os.path.getsize(path)
    with open(path, "rb") as fh:
        fh.seek(max(0, size - _TAIL_BYTES))
        tail = fh.read()
    start = max(
        (_last_record_offset(tail, d, ULog._UNPACK_TYPES) for d in ulog.data_list), default=-1
    )
    if start < 0:
        return False
    pos = start
    n = len(tail)
    while pos + 3 <= n:
        pos += 3 + int.from_bytes(tail[pos : pos + 2], "little")
    return pos != n


def _parse(path: Path, topics: Sequence[str]) -> tuple[Any, bool, list[str]]:
    """Run pyulog on ``path``; returns (ULog, truncated, pyulog's printed lines)."""
    from pyulog.core import ULogException
    from pyulog.exceptions import ULogIncompatibleFlagException

    from quadtune.ulog.bounded import BoundedULog

    printed = io.StringIO()
    for strict in (True, False):
        try:
            # our own handle: pyulog closes it when done but leaves it open when it raises
            with open(path, "rb") as fh, contextlib.redirect_stdout(printed):
                ulog = BoundedULog(fh, list(topics), disable_str_exceptions=not strict)
            break
        except UnicodeDecodeError:
            if not strict:
                raise CorruptLogError(f"{path}: undecodable strings in the log") from None
            printed.write("undecodable strings; read again with lenient string parsing\n")
        except ULogIncompatibleFlagException as exc:
            raise CorruptLogError(f"{path}: {exc} (an unknown incompatible ULog flag)") from None
        except ULogException as exc:
            raise NotAULogError(
                f"{path}: not a ULog file ({exc}; expected the 'ULog' magic header)"
            ) from None
        except Exception as e:  # pyulog on garbage (struct, OS, index, ... errors): corrupt
            raise CorruptLogError(f"{path}: corrupted beyond use ({_describe(e)})") from None
    lines = [ln.strip() for ln in printed.getvalue().splitlines() if ln.strip()]
    return ulog, _tail_truncated(path, ulog), lines


def _describe(exc: BaseException) -> str:
    """What a pyulog failure says about the file, in words rather than exception names."""
    if isinstance(exc, RecursionError):
        return "its format definitions nest too deeply to read"
    if isinstance(exc, MemoryError):
        return "it needs more memory than there is to read"
    if isinstance(exc, OSError | OverflowError):
        return "an offset or a size in it points outside the file"
    if isinstance(exc, UnicodeError):
        return "a name or a string in it is not text"
    if isinstance(exc, struct.error | IndexError):
        return "a message is shorter than its format"
    if isinstance(exc, KeyError):
        return "a message refers to a format or topic that is not defined"
    return "a message does not match its format"


def _pick(
    path: Path,
    datasets: list[Any],
    name: str,
    want: int | None,
    instances: dict[str, tuple[int, tuple[int, ...]]],
) -> Any | None:
    """The dataset of topic ``name`` with multi_id ``want``; by default 0, else the lowest."""
    found = sorted((d for d in datasets if d.name == name), key=lambda d: d.multi_id)
    if not found:
        return None
    ids = tuple(d.multi_id for d in found)
    if want is None:
        chosen = next((d for d in found if d.multi_id == 0), found[0])
    else:
        chosen = next((d for d in found if d.multi_id == want), None)
    if chosen is None:
        raise MissingTopicError(
            f"{path}: topic {name!r} has no instance {want}; instances present: {ids}"
        )
    instances[name] = (chosen.multi_id, ids)
    return chosen


def _bulk_range(datasets: list[Any], start_us: int) -> tuple[float, float]:
    """Robust [begin, end] of the log [s]: medians over topics of their 1st/99th percentile."""
    lo, hi = [], []
    for d in datasets:
        t = seconds_since(d.data["timestamp"], start_us)
        if t.size:
            lo.append(np.percentile(t, 1))
            hi.append(np.percentile(t, 99))
    return (float(np.median(lo)), float(np.median(hi))) if lo else (0.0, 0.0)


def _clean_mask(t_s: np.ndarray, begin: float, end: float) -> tuple[np.ndarray, int, int]:
    """Keep-mask of one topic's samples: drop absurd times, then spikes and backward steps."""
    margin = max(_ABSURD_MARGIN_S, 0.5 * (end - begin))
    keep = (t_s >= begin - margin) & (t_s <= end + margin)
    n_absurd = int(np.count_nonzero(~keep))
    idx = np.flatnonzero(keep)
    t = t_s[idx]
    if t.size > 2:
        # an isolated forward spike: later than its successor while its neighbours are ordered
        spike = np.zeros(t.size, bool)
        spike[1:-1] = (t[1:-1] > t[2:]) & (t[:-2] <= t[2:])
        spike[0] = t[0] > t[1] and t.size > 1 and t[1] <= t[2]
        t_ok = t[~spike]
        back = np.zeros(t.size, bool)
        back[np.flatnonzero(~spike)] = t_ok < np.maximum.accumulate(t_ok)
        bad = spike | back
        keep[idx[bad]] = False
        return keep, n_absurd, int(np.count_nonzero(bad))
    return keep, n_absurd, 0


def _columns(d: Any, names: Sequence[str]) -> np.ndarray | None:
    """Columns of dataset ``d`` as float64 (N, k), or None if one is missing."""
    if not all(n in d.data for n in names):
        return None
    return np.column_stack([d.data[n].astype(np.float64) for n in names])


@dataclass(frozen=True)
class _Variant:
    topic: str
    fields: tuple[str, ...]
    transform: Callable[[np.ndarray, object], np.ndarray] | None = None
    label: str | None = None
    #: A flag field whose 0 means PX4 itself marked the sample invalid (left out, counted).
    valid_flag: str | None = None


def _xyz(prefix: str) -> tuple[str, str, str]:
    return tuple(f"{prefix}[{i}]" for i in range(3))  # type: ignore[return-value]


def _q(prefix: str) -> tuple[str, ...]:
    return tuple(f"{prefix}[{i}]" for i in range(4))


def _q_d_valid(values: np.ndarray, d: Any) -> np.ndarray:
    if "q_d_valid" in d.data:
        values = values.copy()
        values[d.data["q_d_valid"] == 0] = np.nan
    return values


def _neg(values: np.ndarray, d: Any) -> np.ndarray:
    return -values


_VARIANTS: dict[str, tuple[_Variant, ...]] = {
    "pos_ned_m": (_Variant(POSITION_TOPIC, ("x", "y", "z")),),
    "vel_ned_m_s": (_Variant(POSITION_TOPIC, ("vx", "vy", "vz")),),
    "pos_xy_valid": (_Variant(POSITION_TOPIC, ("xy_valid",)),),
    "q_att": (_Variant("vehicle_attitude", _q("q")),),
    "q_sp": (_Variant("vehicle_attitude_setpoint", _q("q_d"), _q_d_valid),),
    "omega_frd_rad_s": (
        _Variant("vehicle_angular_velocity", _xyz("xyz")),
        _Variant("vehicle_attitude", ("rollspeed", "pitchspeed", "yawspeed")),
    ),
    "torque_sp_norm": (
        _Variant("vehicle_torque_setpoint", _xyz("xyz")),
        _Variant("actuator_controls_0", ("control[0]", "control[1]", "control[2]")),
    ),
    "thrust_sp_norm": (
        _Variant("vehicle_thrust_setpoint", ("xyz[2]",)),
        _Variant("actuator_controls_0", ("control[3]",), _neg, "-control[3]"),
        _Variant("vehicle_attitude_setpoint", ("thrust_body[2]",)),
        _Variant("vehicle_attitude_setpoint", ("thrust",), _neg, "-thrust"),
    ),
    "setpoint_pos_ned_m": (
        _Variant("trajectory_setpoint", _xyz("position")),
        _Variant("trajectory_setpoint", ("x", "y", "z")),
        _Variant("vehicle_local_position_setpoint", ("x", "y", "z")),
    ),
    "arming_state": (_Variant("vehicle_status", ("arming_state",)),),
    "nav_state": (_Variant("vehicle_status", ("nav_state",)),),
    "landed": (_Variant("vehicle_land_detected", ("landed",)),),
    "hover_thrust_est": (_Variant("hover_thrust_estimate", ("hover_thrust",), valid_flag="valid"),),
    "rates_sp_frd_rad_s": (_Variant("vehicle_rates_setpoint", ("roll", "pitch", "yaw")),),
    "motors_norm": (_Variant("actuator_motors", tuple(f"control[{i}]" for i in range(4))),),
    "law_engaged": (_Variant("trajectory_law", ("engaged",)),),
    "law_v_ref_m_s": (_Variant("trajectory_law", ("v_ref_m_s",)),),
    "battery_v": (_Variant("battery_status", ("voltage_v",)),),
    "truth_pos_ned_m": (_Variant(TRUTH_TOPIC, ("x", "y", "z")),),
    "truth_vel_ned_m_s": (_Variant(TRUTH_TOPIC, ("vx", "vy", "vz")),),
    "battery_warning": (_Variant("battery_status", ("warning",)),),
}

#: Signals kept as integer states rather than floats.
_STATE_SIGNALS = frozenset({"arming_state", "nav_state", "landed", "pos_xy_valid", "law_engaged"})
#: Signals whose variant must hold a finite value somewhere to be chosen.
_NEEDS_FINITE = frozenset({"setpoint_pos_ned_m"})


def _fmt_fields(v: _Variant) -> str:
    if v.label:
        return v.label
    f = v.fields
    if len(f) > 1 and all(x.endswith("]") for x in f):
        base = f[0].split("[")[0]
        idx = [x.split("[")[1].rstrip("]") for x in f]
        return f"{base}[{idx[0]}..{idx[-1]}]"
    return ",".join(f)


def _signal(
    name: str,
    datasets: Mapping[str, tuple],
    topics: Sequence[str],
    dropped: dict[str, int],
    invalid: dict[str, int],
) -> Series | None:
    """The first variant of signal ``name`` the log holds, as a :class:`Series`.

    Samples PX4 flagged invalid (the variant's ``valid_flag`` is 0) are left out and counted in
    ``invalid``; impossible ones (:func:`~quadtune.ulog.sanity.plausible`) in ``dropped``.
    """
    for v in _VARIANTS[name]:
        if v.topic not in topics or v.topic not in datasets:
            continue
        d, t_s, keep, multi = datasets[v.topic]
        cols = _columns(d, v.fields)
        if cols is None:
            continue
        if v.transform is not None:
            cols = v.transform(cols, d)
        cols, keep = cols[keep], keep.copy()
        if v.valid_flag is not None and v.valid_flag in d.data:
            flagged = np.asarray(d.data[v.valid_flag])[keep] == 0
            if flagged.any():
                invalid[name] = int(np.count_nonzero(flagged))
                cols = cols[~flagged]
                keep[np.flatnonzero(keep)[flagged]] = False
        if name in _NEEDS_FINITE and not np.isfinite(cols).all(axis=1).any():
            continue
        ok = _position_ok(d, keep) if v.topic == POSITION_TOPIC else plausible(name, cols)
        if not ok.all():
            dropped[name] = int(np.count_nonzero(~ok))
        cols = cols[ok]
        values = cols[:, 0] if cols.shape[1] == 1 else cols
        if name in _STATE_SIGNALS:
            values = values.astype(np.int64)
        return Series(t_s[keep][ok], values, f"{v.topic}[{multi}].{_fmt_fields(v)}")
    return None


def _position_ok(d: Any, keep: np.ndarray) -> np.ndarray:
    """Possible local-position samples: position and velocity both (they stay aligned)."""
    ok = np.ones(int(np.count_nonzero(keep)), dtype=bool)
    for name in ("pos_ned_m", "vel_ned_m_s"):
        cols = _columns(d, _VARIANTS[name][0].fields)
        if cols is not None:
            ok &= plausible(name, cols[keep])
    return ok


def _written_by(ulog: Any) -> str | None:
    """``quadtune 0.1.0`` (``sys_name`` and ``ver_sw``) for a log quadtune wrote, else None."""
    name = str(ulog.msg_info_dict.get("sys_name") or "")
    if not name.startswith("quadtune"):
        return None
    return f"{name} {ulog.msg_info_dict.get('ver_sw') or ''}".strip()


def _version(ulog: Any) -> str | None:
    """PX4 version string, e.g. ``v1.16.0``, or the git hash when no release is recorded (a dev
    build, or one that says ``v0.0.0`` because its checkout had no release tag).

    None for a log quadtune wrote: its ``ver_sw`` is quadtune's version, not PX4's.
    """
    if _written_by(ulog) is not None:
        return None
    sw = str(ulog.msg_info_dict.get("ver_sw") or "")
    git = (
        f"git {sw[:8]}"
        if len(sw) >= 7 and all(c in "0123456789abcdef" for c in sw.lower())
        else None
    )
    with contextlib.suppress(Exception):
        v = ulog.get_version_info_str()
        if v and not (git and str(v).startswith("v0.0.0")):  # a build without release tags
            return str(v)
    return git or sw or None


def load_flight(
    path: Path | str,
    *,
    topics: Sequence[str] | None = None,
    instances: Mapping[str, int] | None = None,
    required: Sequence[str] = (POSITION_TOPIC,),
) -> FlightLog:
    """Read the flight signals of the ULog at ``path``.

    ``topics`` limits what is loaded (default :data:`ANALYSIS_TOPICS`); ``instances`` picks a
    multi_id per topic (default 0, or the lowest present). Raises :class:`NotAULogError`,
    :class:`CorruptLogError` (no data at all) or :class:`MissingTopicError` (a ``required``
    topic is absent); damage that leaves data is reported in ``warnings``.
    """
    path = Path(path)
    _check_file(path)
    topics = tuple(ANALYSIS_TOPICS if topics is None else topics)
    ulog, truncated, printed = _parse(path, topics)
    if not ulog.data_list:
        raise CorruptLogError(
            f"{path}: no data (no data messages; {os.path.getsize(path)} bytes, header and"
            " definitions only?)"
        )
    warnings = _read_warnings(path, ulog, truncated, printed)
    data_list = [d for d in ulog.data_list if "timestamp" in d.data]
    start = _start_us(path, data_list, int(ulog.start_timestamp), warnings)
    chosen: dict[str, tuple[int, tuple[int, ...]]] = {}
    datasets = _datasets(path, data_list, topics, dict(instances or {}), start, chosen, warnings)
    _require(path, datasets, required)
    for name, (multi, ids) in chosen.items():
        if len(ids) > 1:
            warnings.append(f"{path}: {name} has instances {ids}; using {multi}")
    dropped: dict[str, int] = {}
    invalid: dict[str, int] = {}
    signals = {name: _signal(name, datasets, topics, dropped, invalid) for name in _SIGNALS}
    warnings.extend(
        f"{path}: {name}: dropped {n} sample(s) with impossible values"
        for name, n in dropped.items()
    )
    pos, vel = signals.pop("pos_ned_m"), signals.pop("vel_ned_m_s")
    if pos is None or vel is None:
        fields = "x, y, z" if pos is None else "vx, vy, vz"
        raise MissingTopicError(f"{path}: {POSITION_TOPIC} has no {fields} fields")
    if not len(pos) or not len(vel):
        raise CorruptLogError(f"{path}: {POSITION_TOPIC} holds no possible position samples")
    ends = [s.t_s[-1] for s in (pos, vel, *signals.values()) if s is not None and len(s)]
    offset = None
    if signals["truth_pos_ned_m"] is not None:
        offset = _truth_origin_offset_m(datasets)
        signals["truth_pos_ned_m"] = _shifted(signals["truth_pos_ned_m"], offset)
    return FlightLog(
        path=path,
        px4_version=_version(ulog),
        start_timestamp_us=start,
        duration_s=float(max(ends)) if ends else 0.0,
        pos_ned_m=pos,
        vel_ned_m_s=vel,
        instances=chosen,
        parameters=dict(ulog.initial_parameters),
        truncated=truncated,
        corrupt=bool(ulog.file_corruption),
        warnings=tuple(warnings),
        written_by=_written_by(ulog),
        invalid_ignored=invalid,
        parameter_changes=_parameter_changes(ulog, start),
        truth_origin_offset_m=offset,
        **signals,  # the optional signals, by field name
    )


def _last_finite(d: Any, field: str) -> float | None:
    x = np.asarray(d.data.get(field, ()), dtype=float)
    x = x[np.isfinite(x)]
    return float(x[-1]) if x.size else None


def _truth_origin_offset_m(datasets: Mapping[str, tuple]) -> tuple[float, float, float]:
    """North, east and down (m) from the estimator's local origin to the truth's, from the two
    topics' last finite ``ref_lat``/``ref_lon``/``ref_alt``; (0, 0) horizontally when either
    has no horizontal origin, and NaN down unless the estimator's altitude is global
    (``z_global``): a height from a range finder, as on run-sih, has no reference to compare."""
    if POSITION_TOPIC not in datasets or TRUTH_TOPIC not in datasets:
        return 0.0, 0.0, math.nan
    est, truth = datasets[POSITION_TOPIC][0], datasets[TRUTH_TOPIC][0]
    refs = [_last_finite(d, f) for d in (est, truth) for f in ("ref_lat", "ref_lon")]
    north = east = 0.0
    if not any(r is None for r in refs):
        lat_e, lon_e, lat_t, lon_t = (float(r) for r in refs)  # type: ignore[arg-type]
        north, east = (float(x) for x in frames.ne_offset_m(lat_e, lon_e, lat_t, lon_t))
    down = math.nan
    alt_e, alt_t = _last_finite(est, "ref_alt"), _last_finite(truth, "ref_alt")
    # a ref_alt of exactly 0 is PX4's "not set" (EKF2 without a global height source)
    if alt_e and alt_t and _last_finite(est, "z_global") == 1.0:
        down = alt_e - alt_t  # the same point: ref_alt_e - z_e = ref_alt_t - z_t
    return north, east, down


def _shifted(truth: Series, offset: tuple[float, float, float]) -> Series:
    values = truth.values.astype(float, copy=True)
    values += np.asarray(offset)
    return Series(truth.t_s, values, f"{truth.source} + origin offset")


#: ``fly``'s logged message for a parameter it applied: ``parameter NAME: OLD -> NEW ...``.
_FLY_PARAM_MESSAGE = re.compile(r"^parameter (\S+): \S+ -> (\S+)")


def _parameter_changes(ulog: Any, start_us: int) -> tuple[tuple[float, str, float], ...]:
    """Parameters changed after the start: PX4's changed-parameter records and ``fly``'s logged
    messages of the parameters it applied, as (t_s, name, value) in time order."""
    out: list[tuple[float, str, float]] = []
    for ts, name, value in getattr(ulog, "changed_parameters", ()) or ():
        t = float(seconds_since(np.array([ts], dtype=np.uint64), start_us)[0])
        if t > 0 and ulog.initial_parameters.get(name) != value:
            out.append((t, str(name), float(value)))
    for m in getattr(ulog, "logged_messages", ()) or ():
        found = _FLY_PARAM_MESSAGE.match(str(getattr(m, "message", "")))
        if found:
            with contextlib.suppress(ValueError):
                t = float(seconds_since(np.array([m.timestamp], dtype=np.uint64), start_us)[0])
                out.append((t, found.group(1), float(found.group(2))))
    return tuple(sorted(out))


def _start_us(path: Path, data_list: list[Any], start_us: int, warnings: list[str]) -> int:
    """The header's start timestamp, or the data's start when the header's is after the data."""
    begin, end = _bulk_range(data_list, start_us)
    if end >= 0.0:
        return start_us
    warnings.append(
        f"{path}: the header's start timestamp is {-end:.6g} s after the data (impossible);"
        " times are counted from the start of the data instead"
    )
    return (start_us + round(begin * 1e6)) % (1 << 64)


def _check_file(path: Path) -> None:
    """A regular file of the 16-byte ULog header to the size limit, or a :class:`LogError`."""
    import stat

    from quadtune.ulog.bounded import max_log_bytes

    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise LogError(f"{path}: no such file") from None
    except OSError as exc:
        raise LogError(f"{path}: cannot read the log ({exc.strerror})") from None
    if not stat.S_ISREG(st.st_mode):
        raise LogError(f"{path}: not a regular file (a directory, FIFO or device)")
    if not os.access(path, os.R_OK):
        raise LogError(f"{path}: cannot read the log (permission denied)")
    if st.st_size < 16:
        raise NotAULogError(f"{path}: not a ULog file (only {st.st_size} bytes)")
    limit = max_log_bytes()
    if st.st_size > limit:
        raise LogError(
            f"{path}: the log is {st.st_size} bytes, over the limit of {limit} bytes"
            " (set QUADTUNE_MAX_LOG_BYTES to read larger logs)"
        )


def _read_warnings(path: Path, ulog: Any, truncated: bool, printed: list[str]) -> list[str]:
    """What went wrong while reading that still left data: one line each."""
    warnings = [
        f"{path}: topic {d.name!r} has no timestamp field; ignored"
        for d in ulog.data_list
        if "timestamp" not in d.data
    ]
    if truncated:
        warnings.append(f"{path}: the file ends in the middle of a message (truncated)")
    if ulog.file_corruption:
        warnings.append(f"{path}: corrupted data; pyulog skipped the invalid messages")
    warnings.extend(f"{path}: damaged format definition, skipped: {e}" for e in ulog.bound_errors)
    warnings.extend(f"{path}: pyulog: {ln}" for ln in printed if "corruption" not in ln.lower())
    if ulog.has_data_appended:
        warnings.append(f"{path}: has appended data (crash dump); it was read as well")
    if ulog.dropouts:
        lost = sum(d.duration for d in ulog.dropouts)
        warnings.append(f"{path}: {len(ulog.dropouts)} logging dropouts, {lost} ms lost in all")
    return warnings


def _datasets(
    path: Path,
    data_list: list[Any],
    topics: Sequence[str],
    want: dict[str, int],
    start_us: int,
    chosen: dict[str, tuple[int, tuple[int, ...]]],
    warnings: list[str],
) -> dict[str, tuple[Any, np.ndarray, np.ndarray, int]]:
    """Per topic: (dataset, t_s, keep-mask, multi_id), with dropped samples counted in warnings."""
    begin, end = _bulk_range(data_list, start_us)
    datasets: dict[str, tuple[Any, np.ndarray, np.ndarray, int]] = {}
    for name in topics:
        d = _pick(path, data_list, name, want.get(name), chosen)
        if d is None:
            continue
        t_s = seconds_since(d.data["timestamp"], start_us)
        keep, n_absurd, n_order = _clean_mask(t_s, begin, end)
        if n_absurd:
            warnings.append(
                f"{path}: {name}: dropped {n_absurd} sample(s) with absurd timestamps"
                f" (outside {begin:.1f}..{end:.1f} s by more than a margin)"
            )
        if n_order:
            warnings.append(f"{path}: {name}: dropped {n_order} non-monotonic sample(s)")
        datasets[name] = (d, t_s, keep, d.multi_id)
    return datasets


def _require(path: Path, datasets: Mapping[str, tuple], required: Sequence[str]) -> None:
    """A :class:`MissingTopicError` for the first required topic without samples."""
    for name in required:
        if name not in datasets or not datasets[name][2].any():
            raise MissingTopicError(
                f"{path}: topic {name!r} is missing; it is needed for the position"
                " (x, y, z, vx, vy, vz)"
                if name == POSITION_TOPIC
                else f"{path}: topic {name!r} is missing"
            )
