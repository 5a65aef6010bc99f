"""Identify k, d, m from a ROS 2 bag (MCAP storage), as a ROS rig records it.

    MPLBACKEND=Agg python examples/identify_rosbag.py [OUT.png]

A simulated drop test (three drops of the thesis robot, k = 2350 N/m, d = 6.09 N s/m,
m = 2.58 kg, 1 kHz) is recorded the way a ROS 2 rig would: the boom encoder's height as
``geometry_msgs/PoseStamped`` on ``/rig/pose`` (header stamps at the measurement, epoch
time), written with rosbags' own MCAP writer.  ``read_hop_log(bag, topic=, field=)`` reads
it (the command line: ``slipcas identify BAG --topic /rig/pose --field pose.position.z``);
the same samples are also written as a CSV.  Checks that the bag and the CSV give the same
estimate (to 1e-9) and that it is within 1 % of the truth; exits non-zero otherwise.
Needs ``pip install "slipcas[ros]"``.
"""
from __future__ import annotations

import shutil
import sys
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from slipcas.identification import identify, read_hop_log, synthesize_hop_log

TRUTH = {"k": 2350.0, "d": 6.09, "m": 2.58}  # N/m, N s/m, kg
RHO0, M_LEG = 0.225, 0.3  # m, kg
EPOCH_NS = 1_700_000_000_000_000_000  # the recording's first stamp, ns since 1970


def write_pose_bag(folder: Path, t: np.ndarray, z: np.ndarray) -> Path:
    """Heights z (m) at times t (s) as PoseStamped messages in a ROS 2 MCAP bag."""
    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    stamps = EPOCH_NS + np.round(t * 1e9).astype(np.int64)
    with Writer(folder, version=9, storage_plugin=StoragePlugin.MCAP) as bag:
        con = bag.add_connection("/rig/pose", "geometry_msgs/msg/PoseStamped", typestore=ts)
        for ns, height in zip(stamps, z):
            stamp = T["builtin_interfaces/msg/Time"](sec=int(ns // 10**9), nanosec=int(ns % 10**9))
            msg = T["geometry_msgs/msg/PoseStamped"](
                header=T["std_msgs/msg/Header"](stamp=stamp, frame_id="world"),
                pose=T["geometry_msgs/msg/Pose"](
                    position=T["geometry_msgs/msg/Point"](x=0.0, y=0.0, z=float(height)),
                    orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)))
            bag.write(con, int(ns) + 200_000,  # received 0.2 ms after the measurement
                      ts.serialize_cdr(msg, "geometry_msgs/msg/PoseStamped"))
    return folder


def main(out: str = "identify_rosbag.png") -> int:
    work = Path(tempfile.mkdtemp(prefix="slipcas-bag-"))
    try:
        csv = work / "drops.csv"
        synthesize_hop_log(csv, apex0=(0.40, 0.38, 0.41), hold=0.4, m_leg=M_LEG, seed=7)
        samples = read_hop_log(csv)
        bag = write_pose_bag(work / "drops_bag", samples.t, samples.z)
        print(f"wrote a ROS 2 MCAP bag of {samples.t.size} PoseStamped messages: "
              f"{sorted(p.name for p in bag.iterdir())}")
        log = read_hop_log(bag, topic="/rig/pose", field="pose.position.z")
        print(f"read {log.t.size} samples from {log.meta['format']}, stamps from the "
              f"{log.meta['stamp']}, first stamp {log.meta['t0_ns']} ns")
        res = identify(bag, rho0=RHO0, m_leg=M_LEG, topic="/rig/pose", field="pose.position.z")
        ref = identify(csv, rho0=RHO0, m_leg=M_LEG)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print(res.summary())
    ok = True
    for name, truth in TRUTH.items():
        b, c = getattr(res, name), getattr(ref, name)
        same = abs(b - c) <= 1e-9 * abs(c)
        err = b / truth - 1
        print(f"{name}: bag {b:.10g}, CSV {c:.10g} (same to 1e-9: {same}), truth {truth:g}, "
              f"error {100 * err:+.2f} %")
        ok = ok and same and abs(err) < 0.01

    plt.rcParams.update({"font.size": 20, "axes.titlesize": 22, "axes.titleweight": "bold",
                         "lines.linewidth": 3.5, "lines.markersize": 9, "legend.fontsize": 15})
    fig, ax = plt.subplots(figsize=(6.4, 4.6))
    ax.plot(log.t, log.z, lw=1.5, label="/rig/pose")
    ax.axhline(RHO0, color="k", ls="--", lw=1, label="rho0")
    ax.set_xlabel("time from the first stamp (s)")
    ax.set_ylim(top=0.47)
    ax.set_ylabel("pose.position.z (m)")
    ax.set_title("ROS 2 bag -> k, d, m")
    ax.locator_params(nbins=4)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    print(f"wrote {out}")
    print("OK" if ok else "FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:2]))
