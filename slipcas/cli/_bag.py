"""ROS-bag options of ``slipcas identify`` and ``slipcas gait``: ``--topic``, ``--field``,
``--stamp`` (reading: :mod:`slipcas.identification.rosbag_io`)."""
from __future__ import annotations

import argparse
from pathlib import Path

from slipcas.cli._common import CliError, input_file

HELP = """\
ROS bags (needs slipcas[ros]): LOG may be a ROS 1 .bag, a ROS 2 bag folder (sqlite3 or
MCAP storage) or its .db3/.mcap file.  --topic names the topic, --field the number in its
messages by path: data (std_msgs/Float64), pose.position.z (geometry_msgs/PoseStamped),
position[hip] (sensor_msgs/JointState, the joint named hip; [0] picks by index).  Times
[s] from the message header stamp or the receive time (--stamp); heights/lengths in m,
angles in rad, torques in N m unless the --*-unit options say otherwise; --height-offset
and --counts-per-m apply as for CSV logs."""

RUN_HELP = """\
Running logs from a bag: one --field Q=PATH per quantity (y, z, theta required; tau,
rho, contact optional), PATH on --topic or written /topic:PATH for another topic, e.g.
--topic /rig/pose --field y=pose.position.y --field z=pose.position.z
--field theta=/rig/joints:position[hip] --field tau=/rig/joints:effort[hip].  The samples
are those of the z topic; other topics are interpolated linearly onto its stamps (contact:
last value), never extrapolated (z samples outside their span are dropped), and a gap
longer than 5 of their median periods is an error."""


def log_input(text: str) -> str:
    """An existing readable file, or a ROS 2 bag folder (holding ``metadata.yaml``)."""
    p = Path(text)
    if p.is_dir() and (p / "metadata.yaml").is_file():
        return text
    if p.is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a folder, not a file (nor a ROS 2 bag folder: "
                                         f"no metadata.yaml)")
    return input_file(text)


def add_bag_arguments(p, running: bool) -> None:
    """Add ``--topic``, ``--field`` (repeatable when ``running``) and ``--stamp``."""
    g = p.add_argument_group("ROS bags", HELP + ("\n" + RUN_HELP if running else ""))
    g.add_argument("--topic", default=None, metavar="NAME",
                   help="the bag topic (hop logs: the height topic; running logs: the topic of "
                        "fields without /topic:)")
    g.add_argument("--field", default=None, action="append", metavar="PATH",
                   help=("field path of the height [m unless --height-unit], e.g. data or "
                         "pose.position.z" if not running else
                         "hop logs: the height field path; running logs: Q=PATH for y, z [m], "
                         "theta [rad], tau [N m], rho [m], contact [0/1] (repeat)"))
    g.add_argument("--stamp", choices=("header", "receive"), default=None,
                   help="sample times [s] from the message header stamp or the recorder's "
                        "receive time (default: header when the type has one, else receive)")


def hop_bag_options(args: argparse.Namespace) -> dict:
    """``topic``, ``field``, ``stamp`` of a hop-log read (only those given)."""
    out = {}
    fields = getattr(args, "field", None)
    if fields:
        if len(fields) > 1:
            raise CliError(f"--field: hop logs take one field (the height), got {len(fields)}")
        if "=" in fields[0]:
            raise CliError(f"--field {fields[0]}: hop logs take a field path (the height), e.g. "
                           f"--field data; Q=PATH is for --running")
        out["field"] = fields[0]
    for k in ("topic", "stamp"):
        if getattr(args, k, None) is not None:
            out[k] = getattr(args, k)
    return out


def run_bag_options(args: argparse.Namespace) -> dict:
    """``topic``, ``field`` (``{quantity: spec}``), ``stamp`` of a running-log read."""
    out = {}
    fields = getattr(args, "field", None)
    if fields:
        spec = {}
        for f in fields:
            q, sep, path = f.partition("=")
            q = q.strip()
            if not sep or not path.strip():
                raise CliError(f"--field {f}: running logs take Q=PATH (Q one of y, z, theta, "
                               f"tau, rho, contact), e.g. --field z=pose.position.z")
            if q in spec:
                raise CliError(f"--field {f}: {q} given twice")
            spec[q] = path.strip()
        out["field"] = spec
    for k in ("topic", "stamp"):
        if getattr(args, k, None) is not None:
            out[k] = getattr(args, k)
    return out
