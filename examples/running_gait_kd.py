"""A running log: its gait (hop frequency, speed, duty cycle, ...) and the leg's k and d.

    MPLBACKEND=Agg python examples/running_gait_kd.py [OUT.png]

A planar run of the thesis robot (TD-SLIP, m = 2.58 kg, rho0 = 0.225 m, k = 2350 N/m,
d = 6.09 N s/m, hip-torque ramp; 12 strides under apex feedback, 1 kHz, 0.2 mm) is logged
as a rig logs it: hip position, leg angle, torque, leg length, contact switch.
``segment_run`` finds every stride (apex, touchdown, bottom, liftoff, next apex),
``gait_metrics`` gives the thesis' gait numbers, and ``identify_running`` fits k and d to
the apex-to-apex strides with the exact map.  Checks the hop frequency and duty cycle
against the simulation's own event times (0.5 %) and k, d against the truth (1 %, inside
their 95 % intervals); exits non-zero otherwise.
"""
from __future__ import annotations

import shutil
import sys
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import slipcas
from slipcas.identification import identify_running, read_run_log
from slipcas.identification.running import gait_metrics, segment_run
from slipcas.identification.running.synthetic import synthesize_run_log

TRUTH = {"k": 2350.0, "d": 6.09}  # N/m, N s/m


def main(out: str = "running_gait_kd.png") -> int:
    robot = slipcas.TdSlip(m=2.58, rho0=0.225)
    work = Path(tempfile.mkdtemp(prefix="slipcas-run-"))
    try:
        run = synthesize_run_log(robot, [TRUTH["k"], TRUTH["d"]], strides=12, seed=4, path=work / "run.csv")
        log = read_run_log(work / "run.csv")  # time [s], y [m], z [m], theta [rad], tau [N m], rho [m], contact
    finally:
        shutil.rmtree(work, ignore_errors=True)
    seg = segment_run(log, rho0=0.225)
    gm = gait_metrics(seg, m=2.58)
    print(gm.text())
    # truth from the simulation: apex times and touchdown / liftoff times of each stride
    t_apex = run.apex[:, 0]
    f_true = 1.0 / np.mean(np.diff(t_apex))
    stance = run.events[:, 2] - run.events[:, 0]
    duty_true = float(np.mean(stance / np.diff(t_apex)))
    f, duty = gm.headline["hop_frequency"], gm.headline["duty_cycle"]
    print(f"hop frequency {f:.4f} Hz (simulation {f_true:.4f} Hz), duty cycle {duty:.4f} "
          f"(simulation {duty_true:.4f})")
    ok = abs(f / f_true - 1) < 0.005 and abs(duty / duty_true - 1) < 0.005

    res = identify_running(log, model=robot, compare_approx=False)
    print(res.summary())
    for i, (name, truth) in enumerate(TRUTH.items()):
        est = getattr(res, name)
        lo, hi = res.ci95[i]
        print(f"{name} = {est:.5g} (truth {truth:g}, error {100 * (est / truth - 1):+.2f} %), "
              f"95 % interval [{lo:.5g}, {hi:.5g}]")
        ok = ok and abs(est / truth - 1) < 0.01 and lo <= truth <= hi

    plt.rcParams.update({"font.size": 20, "axes.titlesize": 22, "axes.titleweight": "bold",
                         "lines.linewidth": 3.5, "lines.markersize": 9, "legend.fontsize": 15})
    fig, ax = plt.subplots(figsize=(6.4, 4.6))
    ax.plot(log.y, log.z, color="C0", lw=2, label="hip path")
    st = log.contact > 0.5
    ax.plot(np.where(st, log.y, np.nan), np.where(st, log.z, np.nan), color="C3", lw=3, label="stance")
    ax.set_xlabel("horizontal position y (m)")
    ax.set_ylabel("hip height z (m)")
    ax.set_title(f"running: k = {res.k:.0f} N/m")
    ax.set_ylim(0.14, None)
    ax.legend(loc="lower center", ncol=2, frameon=False)
    ax.locator_params(nbins=4)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    print(f"wrote {out}")
    print("OK" if ok else "FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:2]))
