"""simulate(): bookkeeping with stub controllers and plants, goal schedules, falls and
NaN plant output, CSV, SSE measures, plants with a parameter change, trajectories."""
from __future__ import annotations

import csv
import io

import numpy as np
import pytest

from slipcas.control import AdaptiveController, SimulationResult, simulate
from slipcas.control.simulation.goals import sinusoid_goal, step_goal
from slipcas.control.simulation.plants import plant_from_model
from slipcas.errors import NoLiftoff


class StubController:
    """u = [goal_z, goal_ydot, 0]; estimate moves by 1 each observed stride."""

    def __init__(self):
        self.p = np.array([100.0, 1.0])
        self.calls = []

    def control(self, X, X_goal):
        return np.array([X_goal[0], X_goal[1], 0.0])

    def observe(self, X, u, X_next):
        self.calls.append(np.array(X_next))
        self.p = self.p + 1.0


class HalfwayPlant:
    """X_next = (X + goal) / 2 with goal read from u; true p = [90, 1.1]."""

    p = np.array([90.0, 1.1])

    def __init__(self, fail_at=None, nan_at=None):
        self.n, self.fail_at, self.nan_at = 0, fail_at, nan_at
        self.last = {}

    def __call__(self, X, u):
        if self.n == self.fail_at:
            raise NoLiftoff(values={"stride": self.n})
        out = (np.asarray(X) + u[:2]) / 2
        if self.n == self.nan_at:
            out[1] = np.nan
        self.n += 1
        self.last = {"t_td": 0.1, "t_b": 0.05, "t_lo": 0.1, "t_stride": 0.5}
        return out


def test_bookkeeping_with_stubs():
    ctl, plant = StubController(), HalfwayPlant()
    r = simulate(ctl, plant, [1.0, 1.0], [2.0, 3.0], 5, adapt_from=2)
    assert r.ok and r.n_strides == 5
    assert r.X.shape == (6, 2) and r.u.shape == (5, 3) and r.p_hat.shape == (6, 2)
    # the plant halves the distance to the goal each stride
    np.testing.assert_allclose(r.X[-1], [2.0 - 1.0 / 32, 3.0 - 2.0 / 32])
    # observe only from stride 2 on (this stub's observe has no update keyword)
    assert len(ctl.calls) == 3
    np.testing.assert_allclose(r.p_hat[:, 0], [100, 100, 100, 101, 102, 103])
    np.testing.assert_allclose(r.t, np.arange(6) * 0.5)
    np.testing.assert_array_equal(r.adapted, [False, False, True, True, True])
    np.testing.assert_allclose(r.p_true, np.tile([90.0, 1.1], (5, 1)))


def test_sse_definitions():
    r = simulate(StubController(), HalfwayPlant(), [1.0, 1.0], [2.0, 3.0], 4)
    s = r.sse()
    Xn, goal = r.X[-1], np.array([2.0, 3.0])
    assert s["sse_a"] == pytest.approx(100 * np.hypot(*(Xn - goal)) / np.hypot(*goal))
    assert s["sse_k"] == pytest.approx(100 * abs(104.0 - 90.0) / 90.0)
    assert s["sse_d"] == pytest.approx(100 * abs(5.0 - 1.1) / 1.1)


def test_goal_sequence_step_and_sinusoid():
    r = simulate(StubController(), HalfwayPlant(), [1.0, 1.0], [[1.0, 1.0], [2.0, 2.0]], 4)
    np.testing.assert_allclose(r.goal, [[1, 1], [2, 2], [2, 2], [2, 2]])
    r = simulate(StubController(), HalfwayPlant(), [1.0, 1.0], step_goal([1, 1], [3, 2], at_stride=2), 4)
    np.testing.assert_allclose(r.goal[:, 0], [1, 1, 3, 3])
    r = simulate(StubController(), HalfwayPlant(), [1.0, 1.0], step_goal([1, 1], [3, 2], at_time=1.0), 4)
    np.testing.assert_allclose(r.goal[:, 0], [1, 1, 3, 3])  # apex times 0, 0.5, 1.0, 1.5
    sched = sinusoid_goal([1.5, 2.0], [0.1, 0.2], period=2.0)
    r = simulate(StubController(), HalfwayPlant(), [1.0, 1.0], sched, 4)
    np.testing.assert_allclose(r.goal[:, 0], 1.5 + 0.1 * np.sin(np.pi * r.t[:4]))


def test_fall_ends_run_with_reason():
    r = simulate(StubController(), HalfwayPlant(fail_at=3), [1.0, 1.0], [2.0, 3.0], 10)
    assert r.status.startswith("fall:") and "liftoff" in r.status
    assert r.n_strides == 3 and r.failed_u is not None
    assert np.isfinite(r.sse()["sse_a"])


def test_nan_plant_output_is_reported_not_propagated(slip):
    """A real controller sees the NaN apex, rejects it; the estimate stays finite."""
    ctl = AdaptiveController(slip, [1440.0, 9.6], predictor="approx")
    real = plant_from_model(slip, [1200.0, 8.0])

    def plant(X, u):
        out = real(X, u)
        return out if real.n < 3 else out * np.nan

    r = simulate(ctl, plant, [1.5, 2.0], [1.5, 2.0], 6)
    assert r.status == "plant output not finite" and r.n_strides == 2
    assert np.all(np.isfinite(ctl.p)) and np.all(np.isfinite(r.p_hat))
    assert ctl.last_update.skipped


def test_real_fall_with_model_plant(slip):
    """Goal far above reach with a plant whose spring is much softer than estimated."""
    ctl = AdaptiveController.from_config("nonadaptive", slip, [2000.0, 3.0])
    plant = plant_from_model(slip, [300.0, 15.0])
    r = simulate(ctl, plant, [1.5, 2.0], [1.75, 2.75], 10)
    assert not r.ok
    assert r.status.startswith(("fall", "controller failed", "plant output"))
    assert np.all(np.isfinite(r.p_hat))


def test_invalid_arguments():
    with pytest.raises(ValueError, match="X0"):
        simulate(StubController(), HalfwayPlant(), [np.nan, 1.0], [2.0, 3.0], 3)
    with pytest.raises(ValueError, match="goals"):
        simulate(StubController(), HalfwayPlant(), [1.0, 1.0], [2.0, 3.0, 4.0], 3)
    with pytest.raises(ValueError, match="strides"):
        simulate(StubController(), HalfwayPlant(), [1.0, 1.0], [2.0, 3.0], -1)


def test_csv_columns_and_values():
    r = simulate(StubController(), HalfwayPlant(), [1.0, 1.0], [2.0, 3.0], 4, label="stub")
    text = r.to_csv()
    rows = list(csv.DictReader(io.StringIO(text)))
    assert len(rows) == 4
    for key in ("stride", "t", "z", "ydot", "z_goal", "ydot_goal", "k_hat", "d_hat", "k_true", "d_true",
                "e_z", "e_ydot", "z_next", "ydot_next", "t_stride", "err_a_pct", "run_status"):
        assert key in rows[0]
    last = rows[-1]
    assert float(last["z_next"]) == pytest.approx(r.X[-1, 0], rel=1e-15)
    # SSE_a recomputed from the CSV columns alone
    zn, yn, zg, yg = (float(last[k]) for k in ("z_next", "ydot_next", "z_goal", "ydot_goal"))
    assert 100 * np.hypot(zn - zg, yn - yg) / np.hypot(zg, yg) == pytest.approx(r.sse()["sse_a"])
    assert last["label"] == "stub"


def test_model_plant_parameter_change(slip):
    plant = plant_from_model(slip, [1200.0, 8.0], change_at=2, p_after=[900.0, 6.0])
    seen = []
    X, u = np.array([1.5, 2.0]), np.array([-0.06, 0.93, 1.0])
    for _ in range(4):
        seen.append(plant.p)
        plant(X, u)
    np.testing.assert_allclose(seen, [[1200, 8], [1200, 8], [900, 6], [900, 6]])
    # the stride itself uses the new parameters (compare with the scipy reference)
    from slipcas.maps.reference import reference_stride

    np.testing.assert_allclose(plant(X, u), reference_stride(slip, X, u, [900.0, 6.0]).X_next, rtol=1e-8)
    ref = plant_from_model(slip, [1200.0, 8.0], kind="reference")
    np.testing.assert_allclose(ref(X, u), reference_stride(slip, X, u, [1200.0, 8.0]).X_next)
    assert ref.last["t_stride"] > 0
    with pytest.raises(ValueError):
        plant_from_model(slip, [1200.0, 8.0], change_at=2)


def test_trajectory_is_continuous_and_hits_apexes(slip):
    ctl = AdaptiveController.from_config("aas", slip, [1440.0, 9.6])
    r = simulate(ctl, plant_from_model(slip, [1200.0, 8.0]), [1.5, 2.0], [1.5, 2.0], 3)
    tr = r.trajectory(slip, samples=40)
    assert np.all(np.diff(tr["t"]) >= 0) and np.all(np.diff(tr["y"]) > 0)
    for n in range(r.n_strides + 1):
        i = np.argmin(np.abs(tr["t"] - r.t[n]))
        assert tr["z"][i] == pytest.approx(r.X[n, 0], abs=1e-6)
    assert tr["stance"].any() and not tr["stance"].all()


def test_empty_result_is_well_formed():
    r = simulate(StubController(), HalfwayPlant(fail_at=0), [1.0, 1.0], [2.0, 3.0], 3)
    assert isinstance(r, SimulationResult) and r.n_strides == 0
    assert np.isnan(r.sse()["sse_a"])
    assert r.to_csv().startswith("label")


def test_result_csv_round_trip(tmp_path):
    """A saved run reads back with every per-stride array and the same SSEs."""
    import slipcas

    model = slipcas.Slip()
    p_true = np.array([1200.0, 8.0])
    ctl = AdaptiveController(model, p_true * 1.2, predictor="approx", deadbeat="approx", compiled=False)
    res = simulate(ctl, plant_from_model(model, p_true), [1.5, 2.0], [1.5, 2.0], 6, adapt_from=2)
    path = tmp_path / "run.csv"
    res.to_csv(path)
    back = SimulationResult.from_csv(path)
    for name in ("X", "goal", "u", "p_hat", "p_true", "X_pred", "error", "adapted", "cond",
                 "t_td", "t_b", "t_lo", "t_stride", "t"):
        np.testing.assert_array_equal(getattr(back, name), getattr(res, name), err_msg=name)
    assert back.update_status == res.update_status and back.control_status == res.control_status
    assert back.control_names == model.control_names and back.status == res.status
    assert back.adapt_from == 2
    assert back.sse() == res.sse()


def test_from_csv_rejects_other_files(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b\n1,2\n")
    with pytest.raises(ValueError, match="bad.csv"):
        SimulationResult.from_csv(bad)
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    with pytest.raises(ValueError, match="no stride"):
        SimulationResult.from_csv(empty)
