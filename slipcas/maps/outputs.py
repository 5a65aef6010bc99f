"""The one definition of a return map's inputs and outputs, and :class:`StrideResult`.

Every return map (exact, AAS, any model) is a ``casadi.Function`` with the inputs
:data:`MAP_INPUTS` and the outputs :data:`MAP_OUTPUTS`, built by :func:`map_function`
from a dict keyed by output name, and read by name (``f(X=..., u=..., p=...)["X_next"]``
or :func:`output_index`), never by position.
"""
from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Mapping

import casadi as ca
import numpy as np

from slipcas.errors import Status
from slipcas.vocabulary import warn_deprecated

__all__ = ["MAP_INPUTS", "MAP_OUTPUTS", "OUTPUT_DOC", "map_function", "output_index", "StrideResult"]

#: inputs of every return map: apex ``[z, ydot]`` (m, m/s), controls (3), ``[k, d]``
MAP_INPUTS = ("X", "u", "p")
#: outputs of every return map, in this order
MAP_OUTPUTS = ("X_next", "t_td", "t_b", "t_lo", "t_stride", "x_td", "x_b", "x_lo", "valid", "status")
#: what each output is, with its unit
OUTPUT_DOC = {
    "X_next": "next apex [z, ydot] (m, m/s)",
    "t_td": "time from apex to touchdown (s)",
    "t_b": "time from touchdown to bottom (maximum compression) (s)",
    "t_lo": "time from touchdown to liftoff (s)",
    "t_stride": "time from apex to the next apex (s)",
    "x_td": "stance state at touchdown (STANCE_STATE)",
    "x_b": "stance state at bottom (STANCE_STATE)",
    "x_lo": "stance state at liftoff (STANCE_STATE)",
    "valid": "1 if the stride completed, else 0",
    "status": "slipcas.Status code (0 = OK)",
}


def map_function(name: str, inputs: tuple, outputs: Mapping[str, object]) -> ca.Function:
    """A return map named ``name`` over ``inputs`` (``X, u, p`` symbols) with ``outputs``
    given by name; every name of :data:`MAP_OUTPUTS` must be present, no other."""
    missing = [k for k in MAP_OUTPUTS if k not in outputs]
    extra = [k for k in outputs if k not in MAP_OUTPUTS]
    if missing or extra:
        raise ValueError(f"map outputs: missing {missing}, unknown {extra}")
    return ca.Function(name, list(inputs), [outputs[k] for k in MAP_OUTPUTS], list(MAP_INPUTS),
                       list(MAP_OUTPUTS))


def output_index(name: str) -> int:
    """Position of output ``name`` in every return map (for the compiled C call)."""
    return MAP_OUTPUTS.index(name)


@dataclass(frozen=True)
class StrideResult:
    """One evaluated stride (:meth:`HopperModel.evaluate`), SI units.

    Attributes
    ----------
    X_next : numpy.ndarray (2,)
        Next apex ``[z, ydot]`` (m, m/s).
    t_td, t_b, t_lo, t_stride : float
        Apex to touchdown; touchdown to bottom; touchdown to liftoff; apex to apex (s).
    x_td, x_b, x_lo : numpy.ndarray (6,)
        Stance state at touchdown, bottom, liftoff
        (:data:`slipcas.models.base.STANCE_STATE`).
    valid : bool
    status : slipcas.Status
    """

    X_next: np.ndarray
    t_td: float
    t_b: float
    t_lo: float
    t_stride: float
    x_td: np.ndarray
    x_b: np.ndarray
    x_lo: np.ndarray
    valid: bool
    status: Status

    @classmethod
    def from_outputs(cls, out: Mapping[str, object]) -> "StrideResult":
        """From a map's numeric outputs (dict of ``casadi.DM`` or arrays, by name)."""
        v = {k: np.asarray(ca.DM(out[k]).full() if isinstance(out[k], ca.DM) else out[k],
                           dtype=float).reshape(-1) for k in MAP_OUTPUTS}
        return cls(
            X_next=v["X_next"], t_td=float(v["t_td"][0]), t_b=float(v["t_b"][0]), t_lo=float(v["t_lo"][0]),
            t_stride=float(v["t_stride"][0]), x_td=v["x_td"], x_b=v["x_b"], x_lo=v["x_lo"],
            valid=bool(v["valid"][0] == 1.0), status=Status(int(v["status"][0])),
        )

    def as_dict(self) -> dict:
        """The outputs by name (arrays and floats)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    # dict-style access, the deprecated spelling of attribute access
    def __getitem__(self, name: str):
        warn_deprecated("evaluate() returns a StrideResult: use result.%s instead of result[%r]" % (name, name),
                        stacklevel=3)
        if name not in MAP_OUTPUTS:
            raise KeyError(name)
        value = getattr(self, name)
        return float(value) if name in ("valid", "status") else value
