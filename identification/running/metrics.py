"""Gait metrics of a running log, per stride and summarised (thesis section 4.3.2)."""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from slipcas.atomic import replacing

from ..result import _jsonable
from .strides import RunSegmentation

__all__ = ["GaitMetrics", "gait_metrics", "METRIC_UNITS"]

#: Unit of each per-stride metric (``energy_change`` in J, or J/kg without a mass).
METRIC_UNITS = {
    "period": "s",
    "hop_frequency": "Hz",
    "speed": "m/s",
    "stride_length": "m",
    "flight_time": "s",
    "stance_time": "s",
    "duty_cycle": "-",
    "max_compression": "% of rho0",
    "apex_height": "m",
    "apex_speed": "m/s",
    "touchdown_angle": "rad",
    "energy_change": "J",
}


@dataclass
class GaitMetrics:
    """Per-stride gait metrics (``strides``: one dict per stride, units :data:`METRIC_UNITS`)
    and their summary (``summary[name] = {"mean", "std", "min", "max"}``; the headline
    values in :attr:`headline`: ``hop_frequency = 1/mean period`` (Hz), ``speed = distance /
    time`` (m/s), ``duty_cycle = total stance / total time`` (-), ...)."""

    log: str
    rho0: float
    m: float | None
    strides: list
    summary: dict
    headline: dict
    excluded: list = field(default_factory=list)

    def __getitem__(self, name: str) -> float:
        return self.headline[name]

    def column(self, name: str) -> np.ndarray:
        """One metric over the strides."""
        return np.array([s[name] for s in self.strides], dtype=float)

    def as_dict(self) -> dict:
        units = dict(METRIC_UNITS)
        if self.m is None:
            units["energy_change"] = "J/kg"
        return {**self.headline, "n_strides": len(self.strides), "log": self.log, "rho0": self.rho0,
                "m": self.m, "summary": self.summary, "strides": self.strides,
                "excluded": self.excluded, "units": units}

    def to_json(self, path: str | Path | None = None) -> str:
        """JSON text with the headline metrics at the top level (``hop_frequency`` in Hz, ...);
        written atomically to ``path`` when given."""
        text = json.dumps(_jsonable(self.as_dict()), indent=2)
        if path is not None:
            with replacing(Path(path)) as tmp:
                Path(tmp).write_text(text + "\n")
        return text

    def text(self) -> str:
        """A short human-readable summary."""
        h = self.headline
        e_unit = "J" if self.m is not None else "J/kg"
        lines = [
            f"Gait of {Path(self.log).name}: {len(self.strides)} strides",
            f"  hop frequency   {h['hop_frequency']:.3f} Hz   (period {h['period']:.4f} s)",
            f"  speed           {h['speed']:.3f} m/s",
            f"  stride length   {h['stride_length']:.3f} m",
            f"  flight / stance {h['flight_time']:.4f} s / {h['stance_time']:.4f} s",
            f"  duty cycle      {h['duty_cycle']:.3f}",
            f"  max compression {h['max_compression']:.1f} % of rho0 = {self.rho0:g} m",
            f"  apex height     {h['apex_height']:.4f} m",
            f"  energy change   {h['energy_change']:+.3g} {e_unit} per stride (mean)",
        ]
        if self.excluded:
            lines.append(f"  excluded ({len(self.excluded)}):")
            lines += [f"    {e['t_start']:.3f}-{e['t_end']:.3f} s  {e['reason']}" for e in self.excluded]
        return "\n".join(lines)


def gait_metrics(seg: RunSegmentation, m: float | None = None) -> GaitMetrics:
    """Gait metrics of the strides of a segmented running log.

    Parameters
    ----------
    seg : RunSegmentation
        From :func:`~.strides.segment_run`.
    m : float, optional
        Body mass, kg: the energy change per stride is in J (else J/kg).

    Returns
    -------
    GaitMetrics
    """
    if m is not None and not (math.isfinite(m) and m > 0):
        raise ValueError(f"m must be a positive mass (kg), got {m!r}")
    g, rho0 = seg.g, seg.rho0
    mass = 1.0 if m is None else float(m)
    rows = []
    for s in seg.strides:
        T = s.period
        L = s.apex_next.y_apex - s.apex.y_apex
        E0 = mass * (g * s.apex.X[0] + 0.5 * s.apex.X[1] ** 2)
        E1 = mass * (g * s.apex_next.X[0] + 0.5 * s.apex_next.X[1] ** 2)
        rows.append({
            "t_apex": s.apex.t_apex, "t_touchdown": s.t_td, "t_bottom": s.t_b, "t_liftoff": s.t_lo,
            "t_next_apex": s.apex_next.t_apex, "period": T, "hop_frequency": 1.0 / T, "speed": L / T,
            "stride_length": L, "stance_time": s.t_stance, "flight_time": T - s.t_stance,
            "duty_cycle": s.t_stance / T, "max_compression": 100.0 * (rho0 - s.rho_min) / rho0,
            "apex_height": float(s.apex.X[0]), "apex_speed": float(s.apex.X[1]),
            "touchdown_angle": s.theta_td, "energy_change": E1 - E0, "sequence": s.sequence,
        })
    summary = {}
    for name in METRIC_UNITS:
        v = np.array([r[name] for r in rows])
        summary[name] = {"mean": float(v.mean()), "std": float(v.std(ddof=1)) if v.size > 1 else 0.0,
                         "min": float(v.min()), "max": float(v.max())}
    T = np.array([r["period"] for r in rows])
    head = {name: summary[name]["mean"] for name in METRIC_UNITS}
    head.update(
        hop_frequency=float(1.0 / T.mean()),
        speed=float(sum(r["stride_length"] for r in rows) / T.sum()),
        duty_cycle=float(sum(r["stance_time"] for r in rows) / T.sum()),
    )
    excluded = [{"t_start": e.t_start, "t_end": e.t_end, "reason": e.reason, "kind": e.kind}
                for e in seg.excluded]
    return GaitMetrics(log=seg.log.path, rho0=rho0, m=m, strides=rows, summary=summary, headline=head,
                       excluded=excluded)
