"""The quadtune exception hierarchy.

Every error a user can cause derives from :class:`QuadtuneError` and from the builtin that
describes it best, so callers may catch either::

    QuadtuneError
    ├── ConfigError(ValueError)          a config file, key or value is wrong
    │   ├── TrajectoryError              the curve breaks a constraint (gradient, crossing)
    │   └── OutputError                  an output path cannot be made or written (exit 2)
    ├── LogError(ValueError)             a ULog is unreadable or lacks what is needed
    │   ├── NotAULogError                not a ULog at all
    │   ├── CorruptLogError              truncated or corrupted beyond use
    │   ├── MissingTopicError(KeyError)  a required topic is absent
    │   ├── NoFlightError                never armed, never airborne, no hover found
    │   └── LogsFailed                   ``analyze`` of many logs: some could not be analysed
    ├── SimulationDiverged(RuntimeError) NaN, flip or left the bounding box
    ├── InfeasibleDesign(ValueError)     ``design``: the vehicle cannot fly what was asked
    ├── LinkError(OSError)               MAVLink transport or protocol failure
    │   ├── LinkTimeout(TimeoutError)    no answer within the timeout
    │   └── VehicleStateError            the vehicle refuses (armed, missing names, types)
    ├── ClusterError(OSError)            the Dask scheduler is unreachable or lost its workers
    └── Declined                         the answer at a prompt was no: nothing was done

Each subclass carries an ``exit_code`` that the CLI returns. ``quadtune fly`` ends with a stop
reason rather than an exception; :data:`FLY_EXIT_CODES` gives each its exit code.
"""

from __future__ import annotations


class QuadtuneError(Exception):
    """Base class of every quadtune error; ``exit_code`` is what the CLI exits with."""

    exit_code = 1


class ConfigError(QuadtuneError, ValueError):
    """A config file, key or value is invalid."""

    exit_code = 2


class TrajectoryError(ConfigError):
    """The trajectory violates a thesis constraint (vanishing gradient, self-crossing)."""


class OutputError(ConfigError, OSError):
    """An output (file or directory) cannot be made or written: the path and the reason.

    Exit 2 like the other bad options: the output path given is the problem (a read-only or
    pseudo file system, no permission, a full disk). Nothing half-written is left behind. It is
    an OSError too, with the OS's ``errno``, ``strerror`` and ``filename``, so a caller that
    adds context to a failed write (``except OSError``) still can.
    """

    def __init__(
        self,
        message: str,
        errno: int | None = None,
        strerror: str | None = None,
        filename: str | None = None,
    ) -> None:
        Exception.__init__(self, message)
        self.message = message
        self.errno, self.strerror, self.filename = errno, strerror, filename

    def __str__(self) -> str:
        return self.message


class LogError(QuadtuneError, ValueError):
    """A ULog cannot be used."""

    exit_code = 3


class NotAULogError(LogError):
    """The file is not a ULog."""

    exit_code = 4


class CorruptLogError(LogError):
    """The file is a ULog but truncated or corrupted beyond use."""

    exit_code = 5


class MissingTopicError(LogError, KeyError):
    """A topic the analysis needs is absent."""

    exit_code = 6

    def __str__(self) -> str:  # KeyError quotes its message; keep it plain
        return str(self.args[0]) if self.args else ""


class NoFlightError(LogError):
    """The log has no armed, airborne or hover segment to work on."""

    exit_code = 7


class LogsFailed(LogError):
    """``analyze`` of many logs: some could not be analysed (the table's error column says
    which and why)."""

    exit_code = 12


class SimulationDiverged(QuadtuneError, RuntimeError):
    """The simulation left its valid envelope (NaN, flip past 90 deg, bounding box).

    Raised after the partial outputs are written; ``partial`` is what the run produced up to
    the stop (the command's result), so a caller can still show it.
    """

    exit_code = 8

    def __init__(self, message: str, partial: object = None) -> None:
        super().__init__(message)
        self.partial = partial


class LinkError(QuadtuneError, OSError):
    """A MAVLink transport or protocol failure."""

    exit_code = 9


class LinkTimeout(LinkError, TimeoutError):
    """No answer from the vehicle within the timeout."""

    exit_code = 10


class VehicleStateError(LinkError):
    """The vehicle state forbids the operation (armed, missing parameters, type mismatch)."""

    exit_code = 11


class InfeasibleDesign(QuadtuneError, ValueError):
    """``design`` refused the request: a budget or the time-scale separation forbids it."""

    exit_code = 20


class ClusterError(QuadtuneError, OSError):
    """The Dask scheduler cannot be reached, has no workers, or lost them mid-run."""

    exit_code = 21


class Declined(QuadtuneError):
    """The answer at a confirmation prompt was no: nothing was done."""

    exit_code = 1


#: ``fly`` stop reason -> exit code; the one table the CLI and the docs use.
FLY_EXIT_CODES: dict[str, int] = {
    "duration": 0,  # --duration is over (the normal end)
    "mode_change": 12,  # someone else (pilot, ground station, PX4 failsafe) left OFFBOARD
    "stream_lost": 13,  # no position sample for offboard.stream_timeout_s
    "estimate_invalid": 14,  # non-finite estimate, or ESTIMATOR_STATUS lacks/spoils it
    "fence": 15,  # left the fence box or the height band
    "limit": 16,  # a tilt or thrust limit active continuously for offboard.limit_stop_s
    "engage_failed": 17,  # not flying in POSCTL/HOLD, takeoff failed, or OFFBOARD refused
    "interrupted": 130,  # SIGINT (Ctrl-C) or SIGTERM
}
