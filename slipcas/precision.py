"""The arithmetic a Function is built for, and the tolerances that go with it.

Every CasADi Function of the package is evaluated in double precision in Python. The C
export can also be built for single precision (``slipcas codegen --precision single``: a
Cortex-M4F has a single-precision FPU only), and a Function whose stopping rules and
checks were chosen for double cannot meet them in float: a Newton iteration asked for a
residual of 1e-14 runs to its iteration cap, and a check that wants 1e-10 fails. The
Functions that solve or check something therefore take their tolerances from a
:class:`Tolerances` record chosen by a ``precision`` option (``"double"`` or
``"single"``), passed as a map option (``model.exact_map(precision="single")``,
``model.approx_map(precision="single")``, ``Deadbeat(model, map_options={"precision":
"single"})``).

Each number is named once here, next to why it has the value it has. A status means the
same thing in both precisions (the same check fails); only the accuracy that counts as
converged differs. The single values are set from float's unit roundoff
(``2**-24 = 6.0e-8``): a residual is accepted when it is about a hundred roundoffs of the
quantity it measures, a Newton iteration stops after a step of a few hundred roundoffs of
the unknown (the next iterate would be accurate to its square, far below float's
resolution), and a positive guard against division by zero is a number that float
represents as a normal number (float's smallest normal number is 1.2e-38; 1e-300 is 0 in
float).
"""
from __future__ import annotations

from dataclasses import dataclass

from slipcas.errors import ArgumentError

__all__ = ["PRECISIONS", "BRANCH_GUARD", "Tolerances", "tolerances", "check_precision", "precision_option"]

#: the precisions a Function can be built for
PRECISIONS = ("double", "single")
#: a guard of an unused branch's denominator that float and double both represent: where
#: the guarded quantity is at least about 1e-6 whenever its branch is selected, it
#: changes no number in either precision (1e-300 would be 0 in float, and 0/0 a NaN)
BRANCH_GUARD = 1e-30


@dataclass(frozen=True)
class Tolerances:
    """The tolerances of one precision (units beside each field).

    Attributes
    ----------
    precision : str
        ``"double"`` or ``"single"``.
    tiny : float
        Positive guard of a denominator or a norm (no unit: used where the guarded quantity
        is many orders of magnitude larger whenever its branch is taken).
    event_abstol : float
        Exact map, event Newton: stop when the event residual is below this (m/s for
        bottom, the liftoff residual's unit for liftoff).
    event_step_tol : float
        Exact map, event Newton: stop after a step below this (s).
    event_residual : float
        Exact map: a solved event whose residual exceeds this (m/s for bottom; times
        ``rho0`` for liftoff) is ``SOLVER_FAILED``.
    bracket_slack : float
        Exact map: a root counts as inside its bracket within this fraction of the step.
    newton_abstol : float
        Deadbeat Newton: stop when the residual (relative apex error) is below this.
    newton_step_tol : float
        Deadbeat Newton: stop after a step below this (rad, m, N m, s).
    deadbeat_tolerance : dict
        Accepted relative apex error of the deadbeat per map (``"approx"``, ``"exact"``);
        above it ``RESIDUAL``.
    polish_abstol : float
        Warm-started exact deadbeat: Broyden steps until the largest scaled residual
        entry is at most this.
    t_tolerance : float
        TD-SLIP deadbeat: accepted ``|t_f - t_lo|`` in units of ``sqrt(rho0/g)``.
    limit_slack : float
        Deadbeat: slack on every limit margin (each margin's unit).
    """

    precision: str
    tiny: float
    event_abstol: float
    event_step_tol: float
    event_residual: float
    bracket_slack: float
    newton_abstol: float
    newton_step_tol: float
    deadbeat_tolerance: dict
    polish_abstol: float
    t_tolerance: float
    limit_slack: float

    def __hash__(self) -> int:  # the dict field: hash by the precision, which fixes every value
        return hash(self.precision)


#: double precision: the values every Python path and the default C export use
DOUBLE = Tolerances(
    precision="double", tiny=1e-300,
    event_abstol=1e-14, event_step_tol=1e-8, event_residual=1e-9, bracket_slack=1e-6,
    newton_abstol=1e-14, newton_step_tol=1e-8, deadbeat_tolerance={"approx": 1e-11, "exact": 1e-10},
    polish_abstol=1e-11, t_tolerance=1e-9, limit_slack=1e-9,
)

#: single precision (float's unit roundoff 6.0e-8): a residual of about a hundred
#: roundoffs is converged; the event times (about 0.1 s, resolution 7e-9 s) stop after a
#: step of 1e-6 s (the next iterate is off by about 10 /s * (1e-6 s)**2 = 1e-11 s); the
#: deadbeat accepts a relative apex error of 2e-5 (the float map itself differs from the
#: double one by a few 1e-6 relative), well inside the 1e-4 the controller promises
SINGLE = Tolerances(
    precision="single", tiny=1e-30,
    event_abstol=1e-6, event_step_tol=1e-6, event_residual=2e-5, bracket_slack=1e-4,
    newton_abstol=2e-6, newton_step_tol=1e-5, deadbeat_tolerance={"approx": 2e-5, "exact": 2e-5},
    polish_abstol=4e-6, t_tolerance=2e-5, limit_slack=2e-5,
)

_BY_NAME = {"double": DOUBLE, "single": SINGLE}


def check_precision(precision, argument: str = "precision") -> str:
    """``precision`` if it is ``"double"`` or ``"single"``, else an
    :class:`~slipcas.errors.ArgumentError` (a ``ValueError``) naming ``argument``."""
    if not isinstance(precision, str) or precision not in _BY_NAME:
        raise ArgumentError(f"{argument} must be 'double' or 'single', got {precision!r}")
    return precision


def tolerances(precision: str = "double") -> Tolerances:
    """The :class:`Tolerances` of ``precision`` (``"double"`` or ``"single"``)."""
    return _BY_NAME[check_precision(precision)]


def precision_option(precision) -> dict:
    """The normalized ``precision`` map option: ``{}`` for double (the default, left out so
    that the options, and the cache keys made of them, of every double map stay as they
    were) and ``{"precision": "single"}`` for single; ``None`` means double."""
    if precision is None or check_precision(precision) == "double":
        return {}
    return {"precision": precision}
