"""Identification on ordinary logger output (integer-ms stamps, sample rate): prints the numbers.

Item 3, integer-millisecond stamps: jittered 500 Hz single-drop logs (the package's
independent simulator, ``synthesize_hop_log``), identified once with the exact stamps and
once with the stamps as a logger writing ``millis()`` stores them (rounded down to whole
ms); prints the k, d, m errors of both and their ratio (the target is at most 1.3).
``--seed-offset`` starts at another seed, for a second set of logs.

Item 5, sample rate: the same hops logged at 1 kHz, 1 MHz and 3.6 MHz (noise scaled so
the noise per 1 kHz window is the same), identified alike; wall time and peak memory of
each, and the time per row against the 1 kHz run (the peer: the same code on 1000x fewer
rows).

Run::

    MPLBACKEND=Agg python benchmarks/identify_logger.py [--seeds 4] [--seed-offset 0] [--rates 1e3,1e6,3.6e6]

Output is also written to benchmarks/results/identify_logger.txt.
"""
from __future__ import annotations

import argparse
import resource
import sys
import time
from pathlib import Path

import numpy as np

from slipcas.identification import HopLog, identify, synthesize_hop_log

TRUTH = dict(k=2350.0, d=6.09, m=2.58)
RHO0, M_LEG = 0.225, 0.3


def _errors(res) -> np.ndarray:
    return 100 * np.abs(np.array([res.k / TRUTH["k"], res.d / TRUTH["d"], res.m / TRUTH["m"]]) - 1)


def integer_ms(seeds: int, out: list[str], offset: int = 0) -> None:
    exact, rounded = [], []
    for seed in range(offset, offset + seeds):
        s = synthesize_hop_log(sample_rate=500.0, jitter=0.2e-3, seed=seed, m_leg=M_LEG, **TRUTH)
        log = s.log
        a = identify([HopLog.from_arrays(log.t, log.z, name=f"exact{seed}")], rho0=RHO0, m_leg=M_LEG)
        t_ms = np.floor(log.t * 1e3)
        keep = np.concatenate([[True], np.diff(t_ms) > 0])  # millis() can repeat a stamp
        b = identify([HopLog.from_arrays(t_ms[keep], log.z[keep], name=f"ms{seed}", time_unit="ms")],
                     rho0=RHO0, m_leg=M_LEG)
        exact.append(_errors(a))
        rounded.append(_errors(b))
        out.append(f"  seed {seed}: exact stamps k/d/m error {np.round(exact[-1], 2).tolist()} %, "
                   f"integer ms {np.round(rounded[-1], 2).tolist()} %")
    e, r = np.max(exact, axis=0), np.max(rounded, axis=0)
    out.append(f"item 3: worst k/d/m error over {seeds} logs (seeds {offset}-{offset + seeds - 1}): exact {np.round(e, 2).tolist()} %, "
               f"integer ms {np.round(r, 2).tolist()} %, ratio {np.round(r / e, 2).tolist()} (target <= 1.3)")


def rates(rate_list: list[float], out: list[str]) -> None:
    base = None
    for rate in rate_list:
        s = synthesize_hop_log(sample_rate=rate, noise=2e-4 * np.sqrt(rate / 1e3), seed=1, m_leg=M_LEG,
                               encoder_cpr=2048 * 64, **TRUTH)
        log = s.log
        t0 = time.perf_counter()
        try:
            res = identify([log], rho0=RHO0, m_leg=M_LEG)
            text = f"k/d/m error {np.round(_errors(res), 2).tolist()} %, identified {res.identified}"
        except Exception as exc:  # noqa: BLE001 - the benchmark reports what happens
            text = f"FAILED: {type(exc).__name__}: {' '.join(str(exc).split())[:200]}"
        wall = time.perf_counter() - t0
        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # MiB (Linux: KiB)
        per_row = wall / log.t.size
        base = base or per_row
        out.append(f"item 5: {rate:9.3g} Hz, {log.t.size:9d} rows: {wall:7.2f} s, peak RSS so far {rss:7.0f} MiB, "
                   f"{per_row * 1e6:.3f} us/row ({per_row / base:.3g}x the 1 kHz run); {text}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--seed-offset", type=int, default=0,
                    help="first seed of the integer-ms logs (another set of logs)")
    ap.add_argument("--rates", default="1e3,1e6,3.6e6")
    ap.add_argument("--skip", choices=("3", "5"), default=None)
    args = ap.parse_args()
    out: list[str] = [f"python {sys.version.split()[0]}, numpy {np.__version__}"]
    if args.skip != "3":
        integer_ms(args.seeds, out, args.seed_offset)
    if args.skip != "5":
        rates([float(r) for r in args.rates.split(",")], out)
    text = "\n".join(out)
    print(text)
    res = Path(__file__).resolve().parent / "results" / "identify_logger.txt"
    res.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
