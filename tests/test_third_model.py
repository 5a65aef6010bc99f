"""A third hopper model defined here alone runs deadbeat, adaptive control and a table.

Issue 13: models own their differences (hooks on ``HopperModel``), so a new model needs no
change in ``control/``. ``StiffLatchSlip`` is a heavier, shorter-legged SLIP with its own
limits (narrower touchdown angles, a longer minimum leg, a wider latch margin), its own
fallback control and its own example control; it keeps SLIP's stance, liftoff rule and AAS.
Every result is checked against scipy (:func:`slipcas.maps.reference.reference_stride`, DOP853 at
1e-12, a separate implementation of the stride) or against the model's own hook values.
"""
from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from slipcas import Slip
from slipcas.control import AdaptiveController, Deadbeat, DeadbeatLimits, simulate
from slipcas.control.deadbeat.table import build_table
from slipcas.control.simulation.plants import plant_from_model
from slipcas.errors import ArgumentError
from slipcas.maps.reference import reference_stride
from slipcas.models.registry import model_class, model_from_name, model_names, register_model

ROOT = Path(__file__).resolve().parents[1]


class StiffLatchSlip(Slip):
    """SLIP with m = 2 kg, rho0 = 0.8 m and tighter deadbeat limits."""

    name = "stifflatch"
    ranges = {"z": (1.0, 1.4), "ydot": (1.0, 2.2), "k": (1600.0, 4000.0), "d": (3.0, 15.0)}

    def __init__(self, m: float = 2.0, rho0: float = 0.8, g: float = 9.81):
        super().__init__(m=m, rho0=rho0, g=g)

    def deadbeat_limit_defaults(self) -> dict[str, float]:
        d = super().deadbeat_limit_defaults()
        d.update(theta_min=-0.6, theta_max=0.2, rho_min=0.7 * self.rho0, latch_margin=0.02 * self.rho0)
        return d

    def fallback_control(self) -> list[float]:
        return [-0.15, self.rho0, self.rho0]

    def example_control(self) -> list[float]:
        return [-0.25, 0.96 * self.rho0, self.rho0]


P = np.array([2400.0, 6.0])
X0 = np.array([1.2, 1.6])


@pytest.fixture(scope="module")
def model():
    return StiffLatchSlip()


def test_limits_come_from_the_model_hook(model):
    L = DeadbeatLimits().resolved(model)
    assert (L.theta_min, L.theta_max) == (-0.6, 0.2)
    assert L.rho_min == pytest.approx(0.56, rel=1e-15)
    assert L.latch_margin == pytest.approx(0.016, rel=1e-15)
    assert Deadbeat(model, map="approx").limits == L


@pytest.mark.parametrize("goal", [[1.25, 1.7], [1.05, 1.35]])  # inject and remove energy
def test_exact_deadbeat_reaches_the_goal_under_scipy(model, goal):
    r = Deadbeat(model, map="exact").solve(X0, goal, P)
    ref = reference_stride(model, X0, r.u, P)
    np.testing.assert_allclose(ref.X_next, goal, rtol=1e-7)
    assert -0.6 <= r.u[0] <= 0.2
    assert min(r.u[1], r.u[2]) >= 0.7 * model.rho0 - 1e-9
    assert r.branch == ("inject" if goal[0] > X0[0] else "remove")


def test_deadbeat_outside_the_hook_limits_is_infeasible(model):
    """Speeding up to 3.6 m/s needs theta_td ~ 0.23 rad: inside SLIP's default limit (pi/6)
    but beyond this model's theta_max = 0.2 rad."""
    from slipcas.control import InfeasibleGoal

    goal = [1.2, 3.6]
    plain = Deadbeat(Slip(m=2.0, rho0=0.8), map="approx").solve(X0, goal, P)
    assert 0.2 < plain.u[0] < math.pi / 6
    with pytest.raises(InfeasibleGoal, match="LIMITS") as exc:
        Deadbeat(model, map="approx").solve(X0, goal, P)
    assert exc.value.closest_u[0] <= 0.2 + 1e-6


def test_adaptive_simulate_tracks_the_goal_and_finds_k_d(model):
    """Adaptive control against a scipy plant (true p = P) from a 25 % wrong start; the exact
    maps predict and invert (the AAS' model error would bias the estimate)."""
    ctl = AdaptiveController(model, [1800.0, 10.0], predictor="exact", deadbeat="exact", compiled=False)
    plant = plant_from_model(model, P, kind="reference")
    goal = [1.22, 1.65]
    res = simulate(ctl, plant, X0, goal, strides=8)
    assert res.status == "ok"
    assert np.all(np.abs(res.p_hat[0] - P) > 0.2 * P)  # it starts far off ...
    np.testing.assert_allclose(res.p_hat[-1], P, rtol=5e-3)  # ... and ends within 0.5 % (0.1 / 0.2 %)
    np.testing.assert_allclose(res.X[-1], goal, rtol=1.5e-3)  # apex within 0.15 % (0.08 %)


def test_small_table_cells_reach_their_goals(model):
    t = build_table(model, z=(1.2, 1.2, 1), ydot=(1.6, 1.6, 1), z_goal=(1.2, 1.3, 2), ydot_goal=(1.6, 1.7, 2),
                    p=P, map="exact", progress=False)
    assert t.control_names == ("theta_td", "rho_td", "rho_lo")
    assert t.control_units == ("rad", "m", "m")
    assert t.model is model
    assert t.feasible.all()
    assert t.rho_lo_eff is not None and np.all(np.isfinite(t.rho_lo_eff))
    for i, zg in enumerate(t.axes[2]):
        for j, yg in enumerate(t.axes[3]):
            ref = reference_stride(model, X0, t.u[0, 0, i, j], P)
            np.testing.assert_allclose(ref.X_next, [zg, yg], rtol=1e-7)
    u, _ = t.lookup(X0, [1.3, 1.7])
    np.testing.assert_allclose(u, t.u[0, 0, 1, 1], rtol=1e-12)


def test_registry_resolves_and_refuses_names():
    assert model_names()[:2] == ("slip", "tdslip")
    assert model_from_name("slip", rho0=0.9).rho0 == 0.9
    with pytest.raises(ArgumentError, match=r"model must be 'slip' or 'tdslip', got 'biped'"):
        model_class("biped")
    try:
        assert register_model(StiffLatchSlip) is StiffLatchSlip
        assert isinstance(model_from_name("stifflatch"), StiffLatchSlip)
        assert "stifflatch" in model_names()
        with pytest.raises(ArgumentError, match="already registered"):
            register_model(type("Other", (Slip,), {"name": "stifflatch"}))
    finally:
        from slipcas.models import registry

        registry.MODELS.pop("stifflatch", None)
    with pytest.raises(ArgumentError, match="HopperModel subclass"):
        register_model(dict)


def test_no_model_name_checks_outside_the_model_modules():
    """``name == "slip"``, ``model == "tdslip"`` or ``name in ("slip", "tdslip")`` style
    checks live only in the model package (slipcas/models/)."""
    pattern = re.compile(r"""([!=]=\s*['"]t?d?slip['"])|(['"]t?d?slip['"]\s*[!=]=)"""
                         r"""|((not\s+)?in\s*\(\s*['"]t?d?slip['"]\s*,)""")
    hits = []
    for folder in ("slipcas", "control", "identification"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            if path.parent == ROOT / "slipcas" / "models":
                continue
            for n, line in enumerate(path.read_text().splitlines(), 1):
                if pattern.search(line):
                    hits.append(f"{path.relative_to(ROOT)}:{n}: {line.strip()}")
    assert hits == []


def test_cli_default_control_is_the_model_hook(model):
    assert model.example_control() == pytest.approx([-0.25, 0.768, 0.8])
    assert math.isclose(Slip().example_control()[1], 0.97)


def test_default_approx_options_are_a_model_hook():
    """The AAS options the controllers, the study and the C export use come from the model
    (no lookup by model name); the old by-name table still agrees for the built-ins."""
    import slipcas
    from slipcas.control.adaptive.controller import AdaptiveController
    from slipcas.control.adaptive.update_law import DEFAULT_MAP_OPTIONS

    class EndSlip(slipcas.Slip):
        name = "end_slip_test"
        default_approx_options = {"variant": "thesis"}

    assert slipcas.TdSlip.default_approx_options == {"variant": "end"} == DEFAULT_MAP_OPTIONS["tdslip"]
    assert slipcas.Slip.default_approx_options == {} == DEFAULT_MAP_OPTIONS["slip"]
    ctl = AdaptiveController(EndSlip(), [1400.0, 9.0])
    assert ctl.approx_options == {"variant": "thesis"}
