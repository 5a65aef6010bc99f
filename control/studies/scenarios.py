"""The thesis' example simulations (chapter 3, Figs. 3.3-3.16) and our ``exact-adaptive``.

Each :class:`Scenario` fixes a model, true parameters, the initial estimate, the goals,
the stride count and the configurations compared; :func:`run_scenario` runs it against
a plant that is *not* the ESM predictor's own discretisation (the exact map at 16 RK8
steps per stance segment, the predictor uses 8; ``plant="reference"`` uses scipy) and
:func:`slipcas.control.studies.scenario_plots.draw` draws the thesis' panels.

Chosen values (inside Table 3.1 / 3.3; the thesis does not print its own):

* SLIP: ``k = 1200 N/m``, ``d = 8 N s/m``, ``m = 1 kg``, ``rho0 = 1 m``; start and goal
  ``[1.5 m, 2.0 m/s]``; goal step to ``[1.7 m, 2.6 m/s]`` at the first apex after
  4.55 s; adaptation from stride 3 (t = 2.2 s); breakage at stride 3 (t = 2.2 s).
* TD-SLIP: ``k = 4800 N/m``, ``d = 9 N s/m``, ``m = 4 kg``, ``rho0 = 0.225 m``; start and
  goal ``[0.30 m, 1.5 m/s]``; goal step to ``[0.33 m, 1.7 m/s]`` at the first apex after
  2.5 s; adaptation from stride 4 (t = 1.4 s); breakage at stride 3 (t = 1.0 s).
* 20 % initial error: ``p0 = 1.2 p``. Breakage: ``p0 = 1.05 p`` before, and the true
  parameters drop to ``p0 / 1.2`` so that the estimate is 20 % off afterwards.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from slipcas.control.adaptive.controller import CONFIG_LABELS, AdaptiveController
from slipcas.control.simulation.goals import sinusoid_goal, step_goal
from slipcas.control.simulation.loop import simulate
from slipcas.control.simulation.plants import plant_from_model
from slipcas.models.base import HopperModel
from slipcas.models.registry import model_class
from slipcas.models.slip import Slip
from slipcas.models.tdslip import TdSlip

__all__ = ["Scenario", "ScenarioResult", "SCENARIOS", "run_scenario", "summary_table",
           "PLANT_STEPS", "RECOVERY_TOL"]

#: RK8 steps per stance segment of the plant's exact map (the ESM predictor uses 8)
PLANT_STEPS = 16
#: threshold (%) of the recovery count after a breakage
RECOVERY_TOL = 0.1

SETUP = {
    "slip": {"cls": Slip, "p": np.array([1200.0, 8.0]), "goal": np.array([1.5, 2.0]),
             "step_to": np.array([1.7, 2.6]), "step_time": 4.55, "adapt_from": 3, "break_at": 3,
             "sin_mean": np.array([1.5, 2.0]), "sin_amp": np.array([0.15, 0.5]), "sin_period": 8.0},
    "tdslip": {"cls": TdSlip, "p": np.array([4800.0, 9.0]), "goal": np.array([0.30, 1.5]),
               "step_to": np.array([0.33, 1.7]), "step_time": 2.5, "adapt_from": 4, "break_at": 3,
               "sin_mean": np.array([0.30, 1.5]), "sin_amp": np.array([0.03, 0.2]), "sin_period": 4.0},
}


@dataclass(frozen=True)
class Scenario:
    """One example simulation (or a set compared in one figure).

    Attributes
    ----------
    name : str
        Command-line name (``fig3.3``, ..., ``exact-adaptive``).
    model : {"slip", "tdslip"}
    kind : {"adapt", "sinusoid", "breakage", "compare"}
        ``adapt``: non-adaptive start, then adaptive, then a goal step (Figs. 3.3, 3.7,
        3.10, 3.14); ``sinusoid``: sinusoidal goal, non-adaptive vs adaptive (3.5,
        3.12); ``breakage``: 5 % error, then a step drop of the true k and d (3.6, 3.9,
        3.13, 3.16); ``compare``: the ``adapt`` setup for every configuration (ours).
    configs : tuple of str
        Configurations run (:data:`slipcas.control.adaptive.CONFIGURATIONS`).
    strides : int
    title : str
        One line for ``--list`` and the figure.
    """

    name: str
    model: str
    kind: str
    configs: tuple
    strides: int
    title: str
    thesis: str = ""

    @property
    def setup(self) -> dict:
        return SETUP[self.model]

    def p_true(self) -> np.ndarray:
        return self.setup["p"].copy()

    def p0(self) -> np.ndarray:
        return (1.05 if self.kind == "breakage" else 1.2) * self.p_true()

    def p_after(self) -> np.ndarray | None:
        return self.p0() / 1.2 if self.kind == "breakage" else None

    def break_at(self) -> int | None:
        return self.setup["break_at"] if self.kind == "breakage" else None

    def adapt_from(self, config: str) -> int:
        return self.setup["adapt_from"] if self.kind in ("adapt", "compare") else 0

    def goals(self) -> Callable:
        s = self.setup
        if self.kind == "sinusoid":
            return sinusoid_goal(s["sin_mean"], s["sin_amp"], s["sin_period"])
        if self.kind == "breakage":
            return step_goal(s["goal"], s["goal"], at_stride=0)
        return step_goal(s["goal"], s["step_to"], at_time=s["step_time"])

    def X0(self) -> np.ndarray:
        return self.setup["goal"].copy()


@dataclass
class ScenarioResult:
    """Runs of one :class:`Scenario`: ``results[config]`` and the model used."""

    scenario: Scenario
    model: object
    results: dict = field(default_factory=dict)
    plant: str = "exact"

    def recovery(self) -> dict[str, int | None]:
        """Breakage scenarios: strides after the breakage until the configuration's
        target error stays below :data:`RECOVERY_TOL` % (AAS and non-adaptive: ``SSE_a``;
        ESM: the larger of ``SSE_k``, ``SSE_d``); None if it never does."""
        at = self.scenario.break_at()
        if at is None:
            return {}
        out = {}
        for c, r in self.results.items():
            if c == "esm":
                rk = r.recovery_stride(at, RECOVERY_TOL, "sse_k")
                rd = r.recovery_stride(at, RECOVERY_TOL, "sse_d")
                out[c] = None if rk is None or rd is None else max(rk, rd)
            else:
                out[c] = r.recovery_stride(at, RECOVERY_TOL, "sse_a")
        return out

    def to_csv(self, path) -> None:
        """All runs in one CSV (column ``label`` = configuration)."""
        with open(path, "w", newline="") as fh:
            for i, r in enumerate(self.results.values()):
                r.to_csv(fh, header=(i == 0))


#: strides of the thesis' adaptive scenarios (Figs. 3.5-3.10 on SLIP, 3.12-3.16 on TD-SLIP)
ADAPT_STRIDES = {"slip": 20, "tdslip": 18}


def _adapt(name, model, config, thesis, fig_t):
    label = model_class(model).label
    return Scenario(name, model, "adapt", (config, "nonadaptive"), ADAPT_STRIDES[model],
                    f"{label}: 20 % error in k, d; non-adaptive, then {CONFIG_LABELS[config].split(' (')[0]}"
                    f" from {fig_t}, then a goal step", thesis)


SCENARIOS: dict[str, Scenario] = {s.name: s for s in [
    _adapt("fig3.3", "slip", "aas", "Fig. 3.3", "t = 2 s"),
    Scenario("fig3.5", "slip", "sinusoid", ("nonadaptive", "aas"), 30,
             "SLIP: sinusoidal goal, 20 % error in k, d; non-adaptive vs AAS adaptive", "Fig. 3.5"),
    Scenario("fig3.6", "slip", "breakage", ("nonadaptive", "aas"), 18,
             "SLIP: 5 % error, leg breakage at t = 2.2 s (error 20 %); non-adaptive vs AAS adaptive",
             "Fig. 3.6"),
    _adapt("fig3.7", "slip", "esm", "Fig. 3.7", "t = 2 s"),
    Scenario("fig3.9", "slip", "breakage", ("nonadaptive", "esm"), 18,
             "SLIP: 5 % error, leg breakage at t = 2.2 s (error 20 %); non-adaptive vs ESM adaptive",
             "Fig. 3.9"),
    _adapt("fig3.10", "tdslip", "aas", "Fig. 3.10", "t = 1.4 s"),
    Scenario("fig3.12", "tdslip", "sinusoid", ("nonadaptive", "aas"), 30,
             "TD-SLIP: sinusoidal goal, 20 % error in k, d; non-adaptive vs AAS adaptive", "Fig. 3.12"),
    Scenario("fig3.13", "tdslip", "breakage", ("nonadaptive", "aas"), 18,
             "TD-SLIP: 5 % error, leg breakage at t = 1.0 s (error 20 %); non-adaptive vs AAS adaptive",
             "Fig. 3.13"),
    _adapt("fig3.14", "tdslip", "esm", "Fig. 3.14", "t = 1.4 s"),
    Scenario("fig3.16", "tdslip", "breakage", ("nonadaptive", "esm"), 18,
             "TD-SLIP: 5 % error, leg breakage at t = 1.0 s (error 20 %); non-adaptive vs ESM adaptive",
             "Fig. 3.16"),
    Scenario("exact-adaptive", "slip", "compare", ("nonadaptive", "aas", "esm", "exact"), 20,
             "SLIP, fig3.3 setup, all four configurations: exact adaptive both tracks and identifies",
             "ours"),
]}


def run_scenario(name: str, plant: str = "exact", strides: int | None = None,
                 model: HopperModel | None = None) -> ScenarioResult:
    """Run every configuration of scenario ``name``.

    Parameters
    ----------
    name : str
        A key of :data:`SCENARIOS`.
    plant : {"exact", "reference"}
        The exact map at :data:`PLANT_STEPS` steps, or the scipy reference stride.
    strides : int, optional
        Override the scenario's stride count.
    model : HopperModel, optional
        Reuse a model instance (its compiled maps) of the right type.

    Returns
    -------
    ScenarioResult
    """
    if name not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r}; known: {', '.join(SCENARIOS)}")
    sc = SCENARIOS[name]
    model = model if model is not None else sc.setup["cls"]()
    out = ScenarioResult(sc, model, plant=plant)
    n = sc.strides if strides is None else int(strides)
    for config in sc.configs:
        ctl = AdaptiveController.from_config(config, model, sc.p0())
        pl = plant_from_model(model, sc.p_true(), change_at=sc.break_at(), p_after=sc.p_after(),
                              kind=plant, steps=PLANT_STEPS if plant == "exact" else None)
        out.results[config] = simulate(ctl, pl, sc.X0(), sc.goals(), n,
                                       adapt_from=sc.adapt_from(config), label=config)
    return out


def summary_table(res: ScenarioResult) -> str:
    """The printed table: final SSE_a, SSE_k, SSE_d (%) per configuration, run status,
    and for breakage scenarios the recovery in strides."""
    rec = res.recovery()
    head = f"{'config':12s} {'SSE_a %':>10s} {'SSE_k %':>10s} {'SSE_d %':>10s}"
    if rec:
        head += f" {'recovery':>9s}"
    lines = [f"{res.scenario.name}: {res.scenario.title}", head]
    for c, r in res.results.items():
        s = r.sse()
        line = f"{c:12s} {s['sse_a']:10.3e} {s['sse_k']:10.3e} {s['sse_d']:10.3e}"
        if rec:
            line += f" {('never' if rec[c] is None else str(rec[c])):>9s}"
        if not r.ok:
            line += f"  [{r.status} after {r.n_strides} strides]"
        lines.append(line)
    if rec:
        lines.append(f"recovery: strides after the breakage until the error stays below {RECOVERY_TOL} % "
                     "(SSE_a; ESM: SSE_k and SSE_d)")
    return "\n".join(lines)

