"""Shared pieces of the running-log tests: one thesis-robot model per session (building a
TD-SLIP's maps costs about a second) and cached reference runs."""
from __future__ import annotations

from functools import lru_cache

import runlog_reference as ref

import slipcas


@lru_cache(maxsize=None)
def robot_model(profile: str = "ramp"):
    """The thesis robot as the fits' model: TdSlip(m=2.58, rho0=0.225)."""
    return slipcas.TdSlip(m=ref.ROBOT["m"], rho0=ref.ROBOT["rho0"], g=ref.ROBOT["g"], torque_profile=profile)


@lru_cache(maxsize=None)
def reference_run(seed: int = 0, strides: int = 30, **kw):
    return ref.make_run(seed=seed, strides=strides, **kw)
