"""The declared Controller and Plant protocols of the closed loop: user classes that satisfy
them run through simulate, one that lacks a member is refused before the first stride
with the member named, the optional members reach the loop (or their defaults do), and
the basin runs through the same stride. The plant here is closed form: each stride halves
the distance to the commanded apex, so the apexes are known exactly."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from slipcas import ApexBelowTouchdown, ArgumentError, SensorError, Status
from slipcas.control import simulate
from slipcas.control.simulation import (
    ControlLaw,
    Controller,
    MeasuringPlant,
    Plant,
    RecordingController,
    ReportingPlant,
    UpdateReport,
    as_controller,
    as_plant,
)
from slipcas.control.simulation.outcome import (
    NON_FINITE_CONTROL,
    NOT_FINITE,
    PLANT_REJECTED,
    check_control,
    check_plant,
)


class Rig:
    """A fake test rig: the apex it reaches is halfway from the current one to the command."""

    def __init__(self):
        self.hops = 0

    def hop(self, X, target):
        self.hops += 1
        return (np.asarray(X, float) + np.asarray(target, float)) / 2


class MyRobot:
    """The guide's minimal user plant: one hop on the rig per call, the event times declared."""

    def __init__(self, rig):
        self.rig = rig
        self.last = {}

    def __call__(self, X, u):
        X_next = self.rig.hop(X, u[:2])
        self.last = {"t_stride": 0.25}
        return X_next


class Aim:
    """A minimal controller: commands the goal; learns nothing but counts what it saw."""

    def __init__(self):
        self.p = np.array([1000.0, 5.0])
        self.seen = []

    def control(self, X, X_goal):
        return np.array([X_goal[0], X_goal[1], 0.0])

    def observe(self, X, u, X_next):
        self.seen.append(np.array(X_next))


@dataclass
class Report:
    X_pred: np.ndarray
    error: np.ndarray
    status: str
    cond: float


class Recorder(Aim):
    """A recording controller: observe takes update= and X_cov=, reports on each stride."""

    def __init__(self):
        super().__init__()
        self.last_control = {"status": "infeasible"}
        self.p_cov = np.eye(2)
        self.calls = []

    def observe(self, X, u, X_next, update=True, X_cov=None):
        self.calls.append((update, None if X_cov is None else np.array(X_cov)))
        return Report(np.array(X_next) + 0.5, np.full(2, -0.5), "ok" if update else "predicted", 3.0)


def test_user_classes_satisfy_the_protocols_and_run():
    robot, ctl = MyRobot(Rig()), Aim()
    assert isinstance(robot, Plant) and isinstance(ctl, Controller)
    assert not isinstance(robot, ReportingPlant)  # no p: the truth is recorded as NaN
    assert not isinstance(ctl, RecordingController)
    r = simulate(ctl, robot, [1.0, 1.0], [2.0, 3.0], 4)
    assert r.ok and r.n_strides == 4 and robot.rig.hops == 4
    np.testing.assert_allclose(r.X[-1], [2.0 - 1.0 / 16, 3.0 - 2.0 / 16], rtol=0, atol=1e-15)
    np.testing.assert_allclose(r.t, 0.25 * np.arange(5))  # the declared event times are read
    assert np.all(np.isnan(r.p_true)) and r.update_status == ["n/a"] * 4
    assert np.all(np.isnan(r.p_cov)) and r.control_status == ["ok"] * 4
    assert r.control_names == ("u0", "u1", "u2") and len(ctl.seen) == 4


def test_any_callable_is_a_plant():
    assert isinstance(lambda X, u: X, Plant)
    assert not isinstance(3.0, Plant)
    r = simulate(Aim(), lambda X, u: (np.asarray(X) + u[:2]) / 2, [1.0, 1.0], [2.0, 3.0], 2)
    assert r.ok and r.X[-1, 0] == 2.0 - 1.0 / 4
    np.testing.assert_array_equal(r.t, [0.0, 1.0, 2.0])  # no event times: the axis counts strides


class NoControl:
    p = np.ones(2)

    def observe(self, X, u, X_next):
        pass


class NoEstimate:
    def control(self, X, X_goal):
        return np.zeros(3)

    def observe(self, X, u, X_next):
        pass


class NoObserve:
    p = np.ones(2)

    def control(self, X, X_goal):
        return np.array([X_goal[0], X_goal[1], 0.0])


@pytest.mark.parametrize("controller, adapt_from, member", [
    (NoControl(), 0, "control"), (NoEstimate(), 0, "attribute p"), (NoObserve(), 0, "observe"),
    (NoObserve(), 2, "observe"),
])
def test_a_missing_member_is_refused_before_the_first_stride(controller, adapt_from, member):
    robot = MyRobot(Rig())
    with pytest.raises(ArgumentError, match=member) as info:
        simulate(controller, robot, [1.0, 1.0], [2.0, 3.0], 4, adapt_from=adapt_from)
    assert "slipcas.control.simulation.Controller" in str(info.value)
    assert robot.rig.hops == 0  # refused at entry, not mid-loop


def test_a_plant_that_is_not_callable_is_refused_by_name():
    ctl = Aim()
    with pytest.raises(ArgumentError, match=r"__call__\(X, u\)") as info:
        simulate(ctl, object(), [1.0, 1.0], [2.0, 3.0], 3)
    assert "slipcas.control.simulation.Plant" in str(info.value) and ctl.seen == []


def test_a_run_that_never_adapts_needs_no_observe():
    ctl = NoObserve()
    assert isinstance(ctl, ControlLaw) and not isinstance(ctl, Controller)  # the protocol it meets
    r = simulate(ctl, MyRobot(Rig()), [1.0, 1.0], [2.0, 3.0], 3, adapt_from=3)
    assert r.ok and r.n_strides == 3 and not r.adapted.any()


class MeasuredRobot(MyRobot):
    """A measuring, reporting plant: true parameters and the apex measurement's covariance."""

    p = np.array([900.0, 4.0])

    def __init__(self, rig, fail_at=None):
        super().__init__(rig)
        self.last_estimate = None
        self.fail_at = fail_at

    def __call__(self, X, u):
        if self.rig.hops == self.fail_at:
            raise SensorError("too few flight samples")
        X_next = super().__call__(X, u)
        self.last_estimate = Report(X_next, X_next, "ok", 0.0)
        self.last_estimate.cov = np.diag([1e-6, 1e-4])
        return X_next


def test_optional_members_reach_the_record():
    robot, ctl = MeasuredRobot(Rig()), Recorder()
    assert isinstance(robot, ReportingPlant) and isinstance(robot, MeasuringPlant)
    assert isinstance(ctl, RecordingController)
    r = simulate(ctl, robot, [1.0, 1.0], [2.0, 3.0], 4, adapt_from=2)
    # observe with update=False before adapt_from (recording), then learning; X_cov from the plant
    assert [u for u, _ in ctl.calls] == [False, False, True, True]
    for _, cov in ctl.calls:
        np.testing.assert_array_equal(cov, np.diag([1e-6, 1e-4]))
    np.testing.assert_array_equal(r.p_true, np.tile([900.0, 4.0], (4, 1)))
    np.testing.assert_array_equal(r.X_pred, r.X[1:] + 0.5)
    assert r.update_status == ["predicted", "predicted", "ok", "ok"] and np.all(r.cond == 3.0)
    assert r.control_status == ["infeasible"] * 4 and np.all(r.p_cov == np.eye(2))


def test_a_sensor_failure_ends_the_run_and_names_it():
    r = simulate(Recorder(), MeasuredRobot(Rig(), fail_at=2), [1.0, 1.0], [2.0, 3.0], 5)
    assert r.status == "sensor failed: apex not measured" and r.n_strides == 2
    assert "flight samples" in r.message and r.failed_u is not None


def test_observe_returning_something_else_records_nothing():
    class Odd(Aim):
        def observe(self, X, u, X_next):
            return {"X_pred": X_next}  # not an UpdateReport

    assert isinstance(Report(np.zeros(2), np.zeros(2), "ok", 1.0), UpdateReport)
    assert not isinstance({"X_pred": 0}, UpdateReport)
    r = simulate(Odd(), MyRobot(Rig()), [1.0, 1.0], [2.0, 3.0], 2)
    assert np.all(np.isnan(r.X_pred)) and r.update_status == ["n/a", "n/a"]


def test_adapters_wrap_once():
    ctl = as_controller(Aim())
    assert as_controller(ctl) is ctl
    plant = as_plant(MyRobot(Rig()))
    assert as_plant(plant) is plant


def test_shared_outcome_checks_per_column():
    u = np.array([[1.0, np.nan, 2.0], [0.0, 1.0, np.inf], [1.0, 1.0, 1.0]])
    assert list(check_control(u)) == ["", NON_FINITE_CONTROL, NON_FINITE_CONTROL]
    assert list(check_control(np.zeros(2))) == [NON_FINITE_CONTROL]  # wrong size
    X = np.array([[1.0, np.nan, 1.0, -0.1], [2.0, 1.0, 1.0, 1.0]])
    assert list(check_plant(X)) == ["", NOT_FINITE, "", "fall: apex height not positive"]
    # a map's status comes first (the study engine's plant), the apex check where it is OK
    out = check_plant(X, np.array([0, 2, int(Status.INVALID_ARGUMENT), 0]))
    assert list(out) == ["", f"fall: {ApexBelowTouchdown.reason}", PLANT_REJECTED, "fall: apex height not positive"]
