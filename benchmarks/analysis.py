"""Gait analysis: our ReturnMap against scipy, same run, same machine.

1. Viability kernel of vibly's SLIP setting (m = 80 kg, rho0 = 1 m, k = 8200 N/m, no
   damping, fixed energy; 180 apex heights x 161 touchdown angles): cells per second of
   the compiled batched exact map (``model.map("exact", compiled=True).batch``, 1 and 2
   threads) and of the brute force with the scipy reference stride (DOP853 with events at
   rtol = atol = 1e-10, cell by cell), the ratio, and the share of cells on which the two
   kernels agree.
2. ``ReturnMap.jacobian(("p",))`` with ``compiled=True`` (called through
   ``ReturnMap.jacobian_eval``) against central differences of the scipy reference stride
   (4 strides at rtol = atol = 1e-10), per model, for the unrolled and the looped exact map,
   on the same strides, timed alternately stride by stride (best of 3 each).

    python benchmarks/analysis.py [--strides 40] [--fd-strides 16] [--scipy-cells 0] [--skip-viability]

``--scipy-cells N`` times the scipy brute force on N random cells instead of the whole
grid (the agreement is then reported on those cells only).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

import slipcas
from slipcas.analysis import viability
from slipcas.maps.exact import DEFAULT_STEPS
from slipcas.maps.reference import reference_jacobian, reference_stride
from slipcas.models.sampling import valid_strides

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from viability_reference import (  # noqa: E402
    brute_force_cells,
    brute_force_kernel,
    vibly_slip_setting,
)


def bench_viability(scipy_cells: int) -> None:
    S = vibly_slip_setting()
    model = slipcas.Slip(m=S["m"], rho0=S["rho0"], g=S["g"])
    p = [S["k"], S["d"]]
    runs = {}
    for threads in (1, 2):
        viability(model, S["z_grid"][:4], S["theta_grid"][:4], p, S["energy"], threads=threads, progress=False)
        runs[threads] = min((viability(model, S["z_grid"], S["theta_grid"], p, S["energy"], threads=threads,
                                       progress=False) for _ in range(3)), key=lambda r: r.seconds)
    ours = runs[1]
    N, M = ours.failed.shape
    if scipy_cells:
        rng = np.random.default_rng(0)
        cells = [(int(rng.integers(N)), int(rng.integers(M))) for _ in range(scipy_cells)]
    else:
        cells = None
    t0 = time.perf_counter()
    zn = brute_force_cells(model, S["z_grid"], S["theta_grid"], S["k"], S["energy"], cells=cells)
    t_sp = time.perf_counter() - t0
    n_sp = N * M if cells is None else len(cells)
    print(f"viability, vibly's SLIP setting: {N} x {M} = {N * M} cells, E = {S['energy']:.6g} J")
    cps_sp = n_sp / t_sp
    for threads, r in runs.items():
        print(f"  ours (exact map, compiled batch, {threads} thread{'s' if threads > 1 else ''}): "
              f"{r.cells_per_second:12,.0f} cells/s  ({r.seconds:.2f} s)  ratio {r.cells_per_second / cps_sp:6.1f}x")
    print(f"  scipy brute force (DOP853 1e-10):          {cps_sp:12,.0f} cells/s  ({t_sp:.1f} s for {n_sp} cells)")
    if cells is None:
        viable_ref, kernel_ref = brute_force_kernel(S["z_grid"], zn)
        print(f"  agreement: cells {100 * np.mean(ours.viable == viable_ref):.2f} %, states "
              f"{100 * np.mean(ours.kernel == kernel_ref):.2f} %, failure flags "
              f"{100 * np.mean(np.isnan(zn) == ours.failed):.2f} %; kernel {ours.kernel.sum()} / {N} states")
    else:
        a = np.array([np.isnan(zn[i, j]) for i, j in cells])
        b = np.array([ours.failed[i, j] for i, j in cells])
        print(f"  failure flags agree on {100 * np.mean(a == b):.2f} % of the {len(cells)} sampled cells")


def matched_steps(model, cases) -> tuple[int, float]:
    """The fewest RK8 steps whose map is at least as accurate as scipy at 1e-10 (errors
    against scipy at 1e-12), and that scipy error."""
    truth = [reference_stride(model, *c).X_next for c in cases]

    def err(values):
        return max(np.max(np.abs(np.ravel(v) - t) / np.abs(t)) for v, t in zip(values, truth))

    e_sp = err([reference_stride(model, *c, rtol=1e-10, atol=1e-10).X_next for c in cases])
    steps = next(s for s in range(3, DEFAULT_STEPS + 1)
                 if err([np.asarray(model.exact_map(s)(*c)[0]) for c in cases]) <= e_sp)
    return steps, e_sp


def best_time(fn, args, repeat: int = 3, number: int = 1) -> float:
    """Best of ``repeat`` timings (s per call, ``number`` calls each) of ``fn(*args)``."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn(*args)
        best = min(best, (time.perf_counter() - t0) / number)
    return best


def bench_jacobian(strides: int, fd_strides: int) -> None:
    """Ours and the scipy central differences on the same strides, timed alternately stride
    by stride (best of 3 each), so that a change of the shared machine's speed during the
    run reaches both; the ratio is the summed FD time over the summed time of ours."""
    tight = dict(rtol=1e-10, atol=1e-10)
    print("Jacobian dX_next/dp: ReturnMap.jacobian_eval(..., wrt=('p',)) of model.map('exact', backend='c'), "
          "vs central differences of scipy (4 strides, DOP853 1e-10); microseconds per call, mean over the same "
          f"{fd_strides} random valid strides, each timed alternately (best of 3 each)")
    for model in (slipcas.Slip(), slipcas.TdSlip()):
        cases = valid_strides(model, strides, seed=1)
        timed = cases[:fd_strides]
        J_true = [reference_jacobian(model, *c, rel=1e-4) for c in cases[:5]]
        matched, e_sp = matched_steps(model, cases)
        for steps in sorted({DEFAULT_STEPS, matched}, reverse=True):
            for looped in (False, True):
                rmap = model.map("exact", compiled=True, looped=looped, steps=steps)
                rmap.jacobian_eval(*cases[0], wrt=("p",))  # compile / load
                t_c, t_fd, ratios = [], [], []
                for c in timed:
                    t_c.append(best_time(lambda *a: rmap.jacobian_eval(*a, wrt=("p",)), c, number=10))
                    t_fd.append(best_time(lambda *a: reference_jacobian(model, *a, **tight), c))
                    ratios.append(t_fd[-1] / t_c[-1])
                err = max(np.linalg.norm(rmap.jacobian_eval(*c, wrt=("p",))["J_p"] - Jt) / np.linalg.norm(Jt)
                          for c, Jt in zip(cases[:5], J_true))
                label = f"{steps} steps{' (as accurate as scipy 1e-10)' if steps == matched else ' (default)'}"
                print(f"  {model.name:7} {'looped  ' if looped else 'unrolled'} {label:40} ours {np.mean(t_c) * 1e6:7.1f}  "
                      f"FD {np.mean(t_fd) * 1e6:8.0f}  ratio {np.sum(t_fd) / np.sum(t_c):6.1f}x (per stride: min "
                      f"{np.min(ratios):5.1f}x, median {np.median(ratios):5.1f}x)  (J error vs FD at 1e-4 steps: "
                      f"{err:.1e})")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--strides", type=int, default=40, help="random valid strides per model (step matching)")
    ap.add_argument("--fd-strides", type=int, default=16, help="of those, the strides timed (ours and FD)")
    ap.add_argument("--scipy-cells", type=int, default=0, help="time scipy on this many random cells (0: all)")
    ap.add_argument("--skip-viability", action="store_true", help="only the Jacobian timing")
    ap.add_argument("--skip-jacobian", action="store_true", help="only the viability timing")
    args = ap.parse_args(argv)
    if not args.skip_viability:
        bench_viability(args.scipy_cells)
    if not args.skip_jacobian:
        bench_jacobian(args.strides, args.fd_strides)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
