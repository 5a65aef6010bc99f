"""``slipcas identify``, ``slipcas identify --running`` and ``slipcas gait`` on ROS bags: the
same numbers in their JSON as from the CSV of the same samples; a bad bag is one line on
stderr, exit 2, and nothing written."""
from __future__ import annotations

import json

import pytest

pytest.importorskip("rosbags")

from _bags import bag_path, hop_bag, run_bag  # noqa: E402

import slipcas  # noqa: E402
from slipcas.cli import main  # noqa: E402
from slipcas.identification import read_hop_log, read_run_log, synthesize_hop_log  # noqa: E402
from slipcas.identification.running.synthetic import synthesize_run_log  # noqa: E402

HOP = ["--rho0", "0.225", "--m-leg", "0.5"]
RUN = ["--topic", "/rig/pose", "--field", "y=pose.position.y", "--field", "z=pose.position.z",
       "--field", "theta=/rig/joints:position[hip]", "--field", "tau=/rig/joints:effort[hip]",
       "--field", "rho=/rig/joints:position[leg]", "--field", "contact=/rig/contact:data"]


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    synthesize_hop_log(d / "hop.csv", seed=3)
    h = read_hop_log(d / "hop.csv")
    hop_bag(bag_path(d, "mcap", "hop"), "mcap", h.t, h.z)
    synthesize_run_log(slipcas.TdSlip(m=2.58, rho0=0.225), [2350.0, 6.09], strides=8, seed=1,
                       path=d / "run.csv")
    run_bag(bag_path(d, "sqlite3", "run"), "sqlite3", read_run_log(d / "run.csv"))
    return d


def one_line_error(capsys, *words):
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and err.startswith("slipcas "), err
    for w in words:
        assert w in err, err
    return err


def test_identify_on_a_ros2_bag_matches_the_csv(logs, tmp_path):
    a, b = tmp_path / "csv.json", tmp_path / "bag.json"
    assert main(["identify", str(logs / "hop.csv"), *HOP, "--json", str(a)]) == 0
    assert main(["identify", str(logs / "hop_mcap"), "--topic", "/rig/height", "--field", "data",
                 *HOP, "--json", str(b)]) == 0
    ja, jb = json.loads(a.read_text()), json.loads(b.read_text())
    for key in ("k", "d", "m"):
        va = ja[key]["estimate"] if isinstance(ja[key], dict) else ja[key]
        vb = jb[key]["estimate"] if isinstance(jb[key], dict) else jb[key]
        assert vb == pytest.approx(va, rel=1e-9), key


def test_gait_and_identify_running_on_a_bag_match_the_csv(logs, tmp_path):
    a, b = tmp_path / "csv.json", tmp_path / "bag.json"
    assert main(["gait", str(logs / "run.csv"), "--json", str(a)]) == 0
    assert main(["gait", str(logs / "run_sqlite3"), *RUN, "--json", str(b)]) == 0
    ga, gb = json.loads(a.read_text()), json.loads(b.read_text())
    assert gb["hop_frequency"] == pytest.approx(ga["hop_frequency"], rel=1e-12)
    a2, b2 = tmp_path / "rcsv.json", tmp_path / "rbag.json"
    assert main(["identify", "--running", str(logs / "run.csv"), "--json", str(a2)]) == 0
    assert main(["identify", "--running", str(logs / "run_sqlite3"), *RUN, "--json", str(b2)]) == 0
    ra, rb = json.loads(a2.read_text()), json.loads(b2.read_text())
    for key in ("k", "d"):
        va = ra[key]["estimate"] if isinstance(ra[key], dict) else ra[key]
        vb = rb[key]["estimate"] if isinstance(rb[key], dict) else rb[key]
        assert vb == pytest.approx(va, rel=1e-9), key


@pytest.mark.parametrize("argv, words", [
    (["identify", "hop_mcap", *HOP], ["--topic", "/rig/height (std_msgs/msg/Float64, "]),
    (["identify", "hop_mcap", "--topic", "/rig/z", "--field", "data", *HOP], ["no topic '/rig/z'",
                                                                            "/rig/height (std_msgs/msg/Float64"]),
    (["identify", "hop_mcap", "--topic", "/rig/height", "--field", "z", *HOP], ["numeric fields: data"]),
    (["identify", "hop_mcap", "--topic", "/rig/height", "--field", "data", "--stamp", "header", *HOP],
     ["--stamp receive"]),
    (["identify", "hop_mcap", "--topic", "/rig/height", "--field", "data", "--field", "x", *HOP],
     ["--field: hop logs take one field"]),
    (["identify", "hop.csv", "--topic", "/rig/height", "--field", "data", *HOP], ["not a ROS bag"]),
    (["gait", "run_sqlite3", "--topic", "/rig/pose", "--field", "z=pose.position.z"], ["no field for y, theta"]),
    (["gait", "run_sqlite3", *RUN[:-2], "--field", "contact"], ["--field contact: running logs take Q=PATH"]),
    (["gait", "run_sqlite3", *RUN[:-2], "--field", "contact=/rig/contact:data.x"],
     ["data is a float, it has no fields", "sample 1"]),
    (["identify", "--running", "run_sqlite3", "--topic", "/rig/pose", "--field", "y=pose.position.y",
      "--field", "z=pose.position.z", "--field", "theta=/rig/knee:position[hip]"], ["no topic '/rig/knee'",
                                                                                    "/rig/joints (sensor_msgs"]),
])
def test_bad_bag_arguments_are_one_line_exit_2_nothing_written(logs, tmp_path, capsys, argv, words):
    out = tmp_path / "out.json"
    argv = [str(logs / a) if (logs / a).exists() and i == 1 + (argv[1] == "--running") else a
            for i, a in enumerate(argv)]
    assert main([*argv, "--json", str(out)]) == 2
    one_line_error(capsys, *words)
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_truncated_bag_on_the_command_line(logs, tmp_path, capsys):
    data = (logs / "hop_mcap" / "hop_mcap.mcap").read_bytes()
    (tmp_path / "cut.mcap").write_bytes(data[: len(data) // 3])
    out = tmp_path / "out.json"
    assert main(["identify", str(tmp_path / "cut.mcap"), "--topic", "/rig/height", "--field", "data",
                 *HOP, "--json", str(out)]) == 2
    one_line_error(capsys, "cannot read the ROS bag", "truncated or damaged")
    assert not out.exists()


def test_help_states_the_bag_options_and_units(capsys):
    for sub in ("identify", "gait"):
        with pytest.raises(SystemExit):
            main([sub, "--help"])
        text = " ".join(capsys.readouterr().out.split())
        for w in ("--topic", "--field", "--stamp", "header stamp", "position[hip]", "Times [s]"):
            assert w in text, (sub, w)
