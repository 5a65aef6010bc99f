"""Failure of a stride is a result, not garbage.

Every CasADi return map in slipcas has a ``status`` output (an integer code from
:class:`Status`) and a ``valid`` output (1 when ``status == 0``).  Numeric APIs such
as :meth:`slipcas.models.base.HopperModel.step` turn a non-zero status into the matching
:class:`StepError` subclass, which names the reason and carries the values involved.
"""
from __future__ import annotations

import enum
from typing import Any, Mapping


class StatusCode(enum.IntEnum):
    """Status codes that say what they mean: ``member.meaning``, from the table given once,
    beside the enum, to :func:`describe` (also the comments of the generated C headers)."""

    @property
    def meaning(self) -> str:
        """What this status means."""
        return _MEANINGS[type(self)][self.name]


_MEANINGS: dict[type, dict[str, str]] = {}


def describe(codes: type[StatusCode], meanings: Mapping[str, str]) -> type[StatusCode]:
    """Register what each member of ``codes`` means (every member needs a text)."""
    missing = [c.name for c in codes if not meanings.get(c.name)]
    if missing:
        raise ValueError(f"{codes.__name__}: no meaning for {missing}")
    _MEANINGS[codes] = dict(meanings)
    return codes


class Status(StatusCode):
    """Status codes returned by the ``status`` output of every map (also in C)."""

    OK = 0
    INVALID_ARGUMENT = 1
    APEX_BELOW_TOUCHDOWN = 2
    NO_COMPRESSION = 3
    NO_BOTTOM = 4
    NO_LIFTOFF = 5
    HIP_HITS_GROUND = 6
    LEG_ANGLE_OUT_OF_RANGE = 7
    NO_NEXT_APEX = 8
    SOLVER_FAILED = 9
    OUTSIDE_APPROXIMATION = 10
    OVERDAMPED = 11




class SlipcasError(Exception):
    """Base class of every error slipcas raises on purpose.

    Each subclass also keeps a built-in base that says what kind of error it is
    (``StepError`` is a ``RuntimeError``, ``InfeasibleGoal`` and ``ArgumentError`` are
    ``ValueError``s, ``UnsafeCacheError`` is a ``PermissionError``), so code that catches
    the built-in class keeps working; ``except slipcas.SlipcasError`` catches them all.
    """


class ArgumentError(SlipcasError, ValueError):
    """An argument that cannot be used: wrong size or shape, not numbers, NaN/Inf, out of
    range. The message names the argument and what was expected."""


class StepError(SlipcasError, RuntimeError):
    """A stride that cannot complete.

    Attributes
    ----------
    status : Status
        The code the map reported.
    values : dict
        The quantities that show why (SI units).
    """

    status: Status = Status.SOLVER_FAILED
    reason: str = "stride failed"

    def __init__(self, message: str | None = None, values: Mapping[str, Any] | None = None):
        self.values = dict(values or {})
        text = message or self.reason
        if self.values:
            shown = ", ".join(f"{k}={_fmt(v)}" for k, v in self.values.items())
            text = f"{text} ({shown})"
        super().__init__(text)


def _fmt(v: Any) -> str:
    try:
        return f"{float(v):.6g}"
    except (TypeError, ValueError):
        return str(v)


class ApexBelowTouchdown(StepError):
    """A stride that cannot complete: apex at or below the touchdown height rho_td*cos(theta_td) (status ``APEX_BELOW_TOUCHDOWN``)."""

    status = Status.APEX_BELOW_TOUCHDOWN
    reason = "apex at or below the touchdown height rho_td*cos(theta_td)"


class NoCompression(StepError):
    """A stride that cannot complete: leg does not compress at touchdown (rho_d >= 0): no stance (status ``NO_COMPRESSION``)."""

    status = Status.NO_COMPRESSION
    reason = "leg does not compress at touchdown (rho_d >= 0): no stance"


class NoBottom(StepError):
    """A stride that cannot complete: no bottom (maximum compression) found in stance (status ``NO_BOTTOM``)."""

    status = Status.NO_BOTTOM
    reason = "no bottom (maximum compression) found in stance"


class NoLiftoff(StepError):
    """A stride that cannot complete: no liftoff: leg force never vanishes and leg never reaches rho_lo in decompression (status ``NO_LIFTOFF``)."""

    status = Status.NO_LIFTOFF
    reason = "no liftoff: leg force never vanishes and leg never reaches rho_lo in decompression"


class HipHitsGround(StepError):
    """A stride that cannot complete: hip reaches the ground during stance (status ``HIP_HITS_GROUND``)."""

    status = Status.HIP_HITS_GROUND
    reason = "hip reaches the ground during stance"


class LegAngleOutOfRange(StepError):
    """A stride that cannot complete: leg angle leaves (-pi/2, pi/2) during stance (status ``LEG_ANGLE_OUT_OF_RANGE``)."""

    status = Status.LEG_ANGLE_OUT_OF_RANGE
    reason = "leg angle leaves (-pi/2, pi/2) during stance"


class NoNextApex(StepError):
    """A stride that cannot complete: non-positive vertical speed at liftoff: there is no next apex (status ``NO_NEXT_APEX``)."""

    status = Status.NO_NEXT_APEX
    reason = "non-positive vertical speed at liftoff: there is no next apex"


class SolverFailed(StepError):
    """A stride that cannot complete: event-time solver did not converge to tolerance (status ``SOLVER_FAILED``)."""

    status = Status.SOLVER_FAILED
    reason = "event-time solver did not converge to tolerance"


class OutsideApproximation(StepError):
    """A stride that cannot complete: outside the domain of the approximate map (overdamped, no real liftoff root, ...) (status ``OUTSIDE_APPROXIMATION``)."""

    status = Status.OUTSIDE_APPROXIMATION
    reason = "outside the domain of the approximate map (overdamped, no real liftoff root, ...)"


class InvalidArgumentStatus(StepError):
    """Raised only if a map reports INVALID_ARGUMENT that Python-side checks missed."""

    status = Status.INVALID_ARGUMENT
    reason = "invalid argument"


class Overdamped(StepError):
    """The leg force never falls to zero while the leg extends after bottom: the leg
    stops extending (or creeps, damping ratio ``d/(2 sqrt(k m)) >= 1``) without lifting off."""

    status = Status.OVERDAMPED
    reason = "overdamped stance: the leg force never vanishes while the leg extends, no liftoff"


ERROR_BY_STATUS: dict[int, type[StepError]] = {
    cls.status: cls
    for cls in (
        ApexBelowTouchdown,
        NoCompression,
        NoBottom,
        NoLiftoff,
        HipHitsGround,
        LegAngleOutOfRange,
        NoNextApex,
        SolverFailed,
        OutsideApproximation,
        InvalidArgumentStatus,
        Overdamped,
    )
}


def error_for_status(status: int, values: Mapping[str, Any] | None = None) -> StepError:
    """The :class:`StepError` instance matching a map's ``status`` output."""
    cls = ERROR_BY_STATUS.get(int(status), SolverFailed)
    return cls(values=values)


class UnsafeCacheError(SlipcasError, PermissionError):
    """The compiled-library cache cannot be trusted: loading a library runs its code, so a
    cache folder that other users can write to, or a library (or its record) owned by
    another user, is refused (as ssh refuses a world-writable key folder)."""


class CompileError(SlipcasError, RuntimeError):
    """Building a compiled library failed (compiler error, full disk, unreadable result);
    the message holds the command and the end of the compiler's output."""


class SensorError(SlipcasError, RuntimeError):
    """A measurement that cannot give a state: a robot plant's flight with too few valid
    sensor samples, or samples the apex estimator refuses (not ballistic, too many outliers).
    Not a fall: the hopper is fine, its apex is unknown. The message names the stride and why."""


#: what each map :class:`Status` means (the reason of the error it raises)
_STATUS_MEANING = {"OK": "stride completed",
                   **{s.name: ERROR_BY_STATUS[int(s)].reason for s in Status if s != Status.OK}}
describe(Status, _STATUS_MEANING)
