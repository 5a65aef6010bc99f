"""ROS bags as logs: the same synthetic hops and runs written as a CSV and, with rosbags'
own writers, as a ROS 1 bag, a ROS 2 sqlite3 bag and a ROS 2 MCAP bag give the same
samples and the same estimates (to 1e-9); the alignment of several topics is checked on
a signal linear interpolation reproduces exactly; every bad bag raises one error saying
what is wrong."""
from __future__ import annotations

import shutil
import sqlite3

import numpy as np
import pytest

pytest.importorskip("rosbags")

import _bags  # noqa: E402
from _bags import KINDS, RUN_FIELDS, bag_path, hop_bag, run_bag, write_bag  # noqa: E402

import slipcas  # noqa: E402
from slipcas.identification import (  # noqa: E402
    HopLogError,
    RunLogError,
    UnitError,
    identify,
    identify_running,
    read_hop_log,
    read_run_log,
    synthesize_hop_log,
)
from slipcas.identification.rosbag_io import is_bag, parse_field  # noqa: E402
from slipcas.identification.running.synthetic import synthesize_run_log  # noqa: E402

RHO0, M_LEG = 0.225, 0.5
HOP_FIELDS = ("data", "pose.position.z", "position[boom]")


def same(a, b, rel=1e-9):
    assert abs(a - b) <= rel * max(abs(a), abs(b), 1.0), (a, b)


@pytest.fixture(scope="module")
def hop_csv(tmp_path_factory):
    """The synthetic drop test as CSV, its samples and its estimate."""
    folder = tmp_path_factory.mktemp("hop")
    path = folder / "hop.csv"
    synthesize_hop_log(path, seed=3)
    log = read_hop_log(path)
    res = identify(path, rho0=RHO0, m_leg=M_LEG)
    assert res.identified
    return folder, log, res


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("field", HOP_FIELDS)
def test_hop_bag_gives_the_csv_estimate(hop_csv, kind, field):
    folder, csv, ref = hop_csv
    path = hop_bag(bag_path(folder, kind, field.replace(".", "_").replace("[", "_")[:-1]), kind, csv.t,
                   csv.z, field=field)
    assert is_bag(path)
    log = read_hop_log(path, topic="/rig/height", field=field)
    np.testing.assert_allclose(log.t, csv.t - csv.t[0], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(log.z, csv.z)
    assert log.meta["t0_ns"] == _bags.EPOCH_NS + round(csv.t[0] * 1e9)
    assert log.meta["stamp"] == ("receive" if field == "data" else "header")
    res = identify(path, rho0=RHO0, m_leg=M_LEG, topic="/rig/height", field=field)
    for a, b in ((res.k, ref.k), (res.d, ref.d), (res.m, ref.m)):
        same(a, b)


def test_hop_bag_units_and_offset_as_for_csv(hop_csv, tmp_path):
    """A bag holding encoder counts (or mm) reads with the CSV options to the same heights."""
    _, csv, _ = hop_csv
    cpm, off = 5000.0, 0.2
    counts = np.round((csv.z - off) * cpm)
    p = hop_bag(tmp_path / "c.bag", "ros1", csv.t, counts)
    log = read_hop_log(p, topic="/rig/height", field="data", height_unit="counts", counts_per_m=cpm,
                       height_offset=off)
    np.testing.assert_allclose(log.z, counts / cpm + off, rtol=0, atol=1e-15)
    pm = hop_bag(tmp_path / "mm.bag", "ros1", csv.t, csv.z * 1e3)
    with pytest.raises(UnitError, match="millimetres"):
        read_hop_log(pm, topic="/rig/height", field="data")
    np.testing.assert_allclose(read_hop_log(pm, topic="/rig/height", field="data", height_unit="mm").z,
                               csv.z, rtol=1e-15)


def test_receive_and_header_stamps_differ_by_the_delay(hop_csv, tmp_path):
    _, csv, _ = hop_csv
    p = hop_bag(tmp_path / "d.bag", "ros1", csv.t, csv.z, field="pose.position.z",
                receive_delay_ns=3_000_000)
    h = read_hop_log(p, topic="/rig/height", field="pose.position.z", stamp="header")
    r = read_hop_log(p, topic="/rig/height", field="pose.position.z", stamp="receive")
    assert r.meta["t0_ns"] - h.meta["t0_ns"] == 3_000_000
    np.testing.assert_allclose(r.t, h.t, atol=1e-12)


# ------------------------------------------------------------------ running logs
@pytest.fixture(scope="module")
def run_csv(tmp_path_factory):
    folder = tmp_path_factory.mktemp("run")
    model = slipcas.TdSlip(m=2.58, rho0=0.225)
    synthesize_run_log(model, [2350.0, 6.09], strides=8, seed=1, path=folder / "run.csv")
    log = read_run_log(folder / "run.csv")
    res = identify_running(folder / "run.csv", model=model, compare_approx=False)
    return folder, log, res, model


FIELDS = {**RUN_FIELDS, "contact": "/rig/contact:data"}


@pytest.mark.parametrize("kind", KINDS)
def test_run_bag_gives_the_csv_log_and_estimate(run_csv, kind):
    folder, csv, ref, model = run_csv
    path = run_bag(bag_path(folder, kind), kind, csv)
    log = read_run_log(path, topic="/rig/pose", field=FIELDS)
    np.testing.assert_allclose(log.t, csv.t - csv.t[0], rtol=0, atol=1e-12)
    for q in ("y", "z", "theta", "tau", "rho", "contact"):
        np.testing.assert_array_equal(getattr(log, q), getattr(csv, q), err_msg=q)
    assert log.meta["dropped"] == 0 and log.meta["reference_topic"] == "/rig/pose"
    res = identify_running(path, model=model, compare_approx=False, topic="/rig/pose", field=FIELDS)
    same(res.k, ref.k)
    same(res.d, ref.d)


def test_run_topics_at_other_stamps_are_interpolated_not_extrapolated(run_csv, tmp_path):
    """Joint states at 400 Hz, 0.3 ms after the poses, starting later and ending earlier:
    a linear leg angle comes back exactly at the pose stamps, and the pose samples outside
    the joint topic's span are dropped."""
    _, csv, _, _ = run_csv
    n = csv.t.size
    lin = csv.t.copy()
    lin_log = type(csv)(path="lin", t=csv.t, y=csv.y, z=csv.z, theta=-0.3 + 0.01 * lin, tau=0.5 + 0.2 * lin,
                        rho=csv.rho, contact=csv.contact, rows=csv.rows)
    jt = np.arange(0.0103, csv.t[-1] - 0.02, 0.0025)
    p = run_bag(tmp_path / "r.bag", "ros1", lin_log, joint_t=jt)
    log = read_run_log(p, topic="/rig/pose", field=RUN_FIELDS)
    keep = (csv.t >= jt[0]) & (csv.t <= jt[-1])
    assert log.meta["dropped"] == n - keep.sum() > 0
    np.testing.assert_allclose(log.theta, -0.3 + 0.01 * csv.t[keep], rtol=0, atol=1e-12)
    np.testing.assert_allclose(log.tau, 0.5 + 0.2 * csv.t[keep], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(log.z, csv.z[keep])
    # a gap of 50 ms in the joint states (20 periods) is refused
    gap = jt[(jt < 1.0) | (jt > 1.05)]
    p2 = run_bag(tmp_path / "gap.bag", "ros1", lin_log, joint_t=gap)
    with pytest.raises(RunLogError, match=r"'/rig/joints' has a gap of 0\.05\d* s .*cannot interpolate"):
        read_run_log(p2, topic="/rig/pose", field=RUN_FIELDS)


def test_run_bag_option_errors(run_csv, tmp_path):
    folder, csv, _, _ = run_csv
    p = run_bag(tmp_path / "o.bag", "ros1", csv)
    with pytest.raises(RunLogError, match="no field for theta"):
        read_run_log(p, topic="/rig/pose", field={"y": "pose.position.y", "z": "pose.position.z"})
    with pytest.raises(RunLogError, match=r"quantities of a running log are"):
        read_run_log(p, topic="/rig/pose", field={**RUN_FIELDS, "speed": "pose.position.x"})
    with pytest.raises(RunLogError, match=r"theta_column='a' \(CLI --theta-col\) applies to CSV"):
        read_run_log(p, topic="/rig/pose", field=RUN_FIELDS, theta_column="a")
    with pytest.raises(RunLogError, match=r"not a ROS bag"):
        read_run_log(folder / "run.csv", topic="/rig/pose", field=RUN_FIELDS)
    deg = read_run_log(p, topic="/rig/pose", field=RUN_FIELDS, angle_unit="deg")
    np.testing.assert_allclose(deg.theta, csv.theta * np.pi / 180)


# ------------------------------------------------------------------ bad bags
def small_hop_bag(path, kind="ros1", n=20):
    t = np.arange(n) * 1e-3
    return hop_bag(path, kind, t, 0.3 + 0.0 * t, field="pose.position.z")


@pytest.mark.parametrize("field, words", [
    ("pose.position.w", "no field 'w' .*numeric fields: .*pose.position.x, pose.position.y, pose.position.z"),
    ("height", "no field 'height' of geometry_msgs/msg/PoseStamped; its numeric fields: header.seq, header.stamp.sec"),
    ("header.frame_id", r"header.frame_id is a str \('world'\), not a number"),
    ("pose.position", "is a geometry_msgs/msg/Point message, not a number; its numeric fields: pose.position.x"),
    ("pose[0]", r"pose \(geometry_msgs/msg/Pose\) is not an array"),
    ("std_msgs/Float64.data", "carries geometry_msgs/msg/PoseStamped, not std_msgs/Float64"),
    ("pose..z", "cannot read"),
])
def test_missing_or_non_numeric_field(tmp_path, field, words):
    p = small_hop_bag(tmp_path / "b.bag")
    with pytest.raises(HopLogError, match=words):
        read_hop_log(p, topic="/rig/height", field=field)


def test_type_prefix_and_index_paths(tmp_path):
    assert parse_field("sensor_msgs/JointState.position[hip]") == (
        "sensor_msgs/JointState", [("attr", "position"), ("name", "hip")])
    assert parse_field("position[1]")[1] == [("attr", "position"), ("index", 1)]
    p = small_hop_bag(tmp_path / "b.bag")
    assert read_hop_log(p, topic="/rig/height", field="geometry_msgs/msg/PoseStamped.pose.position.z").z[0] == 0.3
    t = np.arange(20) * 1e-3
    pj = hop_bag(tmp_path / "j.bag", "ros1", t, 0.3 + t, field="position[boom]")
    np.testing.assert_array_equal(read_hop_log(pj, topic="/rig/height", field="position[1]").z, 0.3 + t)
    for bad, words in (("position[knee]", "no joint 'knee' in position; the message's names: hip, boom"),
                       ("position[5]", r"index 5 out of range, position holds 2"),
                       ("position", r"array of 2 number\(s\): pick one, e.g. position\[0\] or position\[hip\]")):
        with pytest.raises(HopLogError, match=words):
            read_hop_log(pj, topic="/rig/height", field=bad)


def test_missing_topic_lists_the_topics_with_their_types(tmp_path):
    p = small_hop_bag(tmp_path / "b.bag")
    with pytest.raises(HopLogError, match=r"no topic '/rig/z' in the bag .*its topics: /rig/height "
                                          r"\(geometry_msgs/msg/PoseStamped, 20 messages\)"):
        read_hop_log(p, topic="/rig/z", field="pose.position.z")
    with pytest.raises(HopLogError, match=r"give the height topic and field .*the bag's topics: /rig/height"):
        read_hop_log(p)


@pytest.mark.parametrize("kind", KINDS)
def test_truncated_bags(tmp_path, kind):
    p = small_hop_bag(bag_path(tmp_path, kind, "full"), kind, n=200)
    if kind == "ros1":
        data = p.read_bytes()
        cut = tmp_path / "cut.bag"
        cut.write_bytes(data[: len(data) // 2])
    else:
        cut = tmp_path / "cut"
        shutil.copytree(p, cut)
        storage = next(f for f in cut.iterdir() if f.suffix in (".db3", ".mcap"))
        storage.write_bytes(storage.read_bytes()[: storage.stat().st_size // 2])
    with pytest.raises(HopLogError, match="cannot read the ROS bag: .*truncated or damaged"):
        read_hop_log(cut, topic="/rig/height", field="pose.position.z")


def test_unindexed_ros1_bag(tmp_path):
    """A recorder killed before closing leaves a bag without index (index_pos 0)."""
    from rosbags.rosbag1 import Writer

    ts = _bags.typestore("ros1")
    w = Writer(tmp_path / "open.bag")
    w.open()
    con = w.add_connection("/rig/height", "std_msgs/msg/Float64", typestore=ts)
    for i in range(10):
        w.write(con, _bags.EPOCH_NS + i, ts.serialize_ros1(_bags.float64(ts, "ros1", 0, 0.3), "std_msgs/msg/Float64"))
    shutil.copy(tmp_path / "open.bag", tmp_path / "killed.bag")
    w.close()
    with pytest.raises(HopLogError, match="not indexed.*rosbag reindex"):
        read_hop_log(tmp_path / "killed.bag", topic="/rig/height", field="data")


def test_unknown_message_type_and_topic_without_messages(tmp_path):
    """A ROS 2 bag without message definitions (as recorders before ROS 2 Iron wrote them)
    holding a robot-specific type; and a topic that was advertised but never published."""
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import get_types_from_msg

    ts = _bags.typestore("sqlite3")
    ts.register(get_types_from_msg("float64 height", "rig_msgs/msg/Hop"))
    with Writer(tmp_path / "u", version=9) as w:
        c = w.add_connection("/rig/hop", "rig_msgs/msg/Hop", typestore=ts)
        w.add_connection("/rig/empty", "std_msgs/msg/Float64", typestore=ts)
        for i in range(5):
            w.write(c, i, ts.serialize_cdr(ts.types["rig_msgs/msg/Hop"](height=0.3), "rig_msgs/msg/Hop"))
    with pytest.raises(HopLogError, match="'/rig/empty' .* has no messages"):
        read_hop_log(tmp_path / "u", topic="/rig/empty", field="data")
    db = sqlite3.connect(tmp_path / "u" / "u.db3")
    db.execute("DELETE FROM message_definitions")
    db.commit()
    db.close()
    with pytest.raises(HopLogError, match="unknown message type 'rig_msgs/msg/Hop' on topic '/rig/hop'"):
        read_hop_log(tmp_path / "u", topic="/rig/hop", field="height")


def test_stamp_problems(tmp_path):
    t = np.arange(20) * 1e-3
    p = hop_bag(tmp_path / "f.bag", "ros1", t, 0.3 + t)
    with pytest.raises(HopLogError, match="has no header stamp: use the receive time"):
        read_hop_log(p, topic="/rig/height", field="data", stamp="header")
    with pytest.raises(HopLogError, match="stamp='now': use 'header' or 'receive'"):
        read_hop_log(p, topic="/rig/height", field="data", stamp="now")
    ts = _bags.typestore("ros1")
    zero = [_bags.pose(ts, "ros1", 0, z=0.3) for _ in t]  # a publisher that never sets the stamp
    pz = write_bag(tmp_path / "z.bag", "ros1",
                   [("/rig/height", "geometry_msgs/msg/PoseStamped", _bags.stamps_ns(t), zero)])
    with pytest.raises(HopLogError, match="header stamps of topic '/rig/height' are all 0 ns"):
        read_hop_log(pz, topic="/rig/height", field="pose.position.z")
    assert read_hop_log(pz, topic="/rig/height", field="pose.position.z", stamp="receive").t.size == 20
    back = _bags.stamps_ns(t)
    back[5] = back[3]
    msgs = [_bags.pose(ts, "ros1", a, z=0.3) for a in back]
    pb = write_bag(tmp_path / "b.bag", "ros1", [("/rig/height", "geometry_msgs/msg/PoseStamped",
                                                 _bags.stamps_ns(t), msgs)])
    with pytest.raises(HopLogError, match="sample 6: time not increasing"):
        read_hop_log(pb, topic="/rig/height", field="pose.position.z")


def test_not_a_bag_and_csv_options(tmp_path, hop_csv):
    folder, _, _ = hop_csv
    (tmp_path / "x.bag").write_text("hello")
    with pytest.raises(HopLogError, match="cannot read the ROS bag: .*magic"):
        read_hop_log(tmp_path / "x.bag", topic="/a", field="data")
    (tmp_path / "dir").mkdir()
    with pytest.raises(HopLogError, match="not a ROS bag"):
        read_hop_log(tmp_path / "dir", topic="/a", field="data")
    with pytest.raises(HopLogError, match="not a ROS bag"):
        read_hop_log(folder / "hop.csv", topic="/rig/height", field="data")
    p = small_hop_bag(tmp_path / "b.bag")
    with pytest.raises(HopLogError, match=r"time_unit='ms' \(CLI --time-unit\) applies to CSV logs"):
        read_hop_log(p, topic="/rig/height", field="pose.position.z", time_unit="ms")
    with pytest.raises(ValueError, match="logs: topic applies to files"):
        identify((np.arange(10.0), np.ones(10)), rho0=RHO0, m_leg=M_LEG, topic="/a")


def test_without_rosbags_the_error_says_what_to_install(tmp_path, monkeypatch):
    import builtins

    p = small_hop_bag(tmp_path / "b.bag")
    real = builtins.__import__

    def no_rosbags(name, *a, **k):
        if name.startswith("rosbags"):
            raise ImportError(name)
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_rosbags)
    with pytest.raises(HopLogError, match=r"pip install 'slipcas\[ros\]'"):
        read_hop_log(p, topic="/rig/height", field="pose.position.z")
