"""``slipcas codegen``: export the apex-time controller as plain C (CasADi code generator).

Exit codes: 0 written, 2 bad input (message on stderr).
"""
from __future__ import annotations

import argparse

from slipcas.cli._common import add_model_arguments, fail, model_from_args

DESCRIPTION = """\
Write plain C99 (no dynamic memory, only libm) for one hopper model into OUT:
slipcas_<model>.c/.h (documented API with status codes and static work arrays),
slipcas_<model>_casadi.c/.h (CasADi's generated code), example_main.c (one adaptive
stride), bench_main.c (timing in C), a Makefile and a README.md.

Functions (--functions, comma separated, default all):
  approx_map       (X, u, p) -> X_next, t_stride, status          AAS map
  approx_jac_p     (X, u, p) -> X_next, J = dX_next/dp, status
  deadbeat         (X, X_goal, p) -> u, status                    AAS inversion (fast_newton)
  adaptive_update  (X, u, X_next, p_hat, bounds) -> p_new, e, J, ... status   update (3.8)
  exact_map        (X, u, p) -> X_next, t_stride, status          exact map (large C, ~1-4 MB)
  exact_jac_p      (X, u, p) -> X_next, J, status
  hop_stride       (h, theta, c) -> z_bottom, h_next, t_bottom, t_stride, status
  hop_jac_theta    (h, theta, c) -> y = [z_bottom, h_next], J = dy/dtheta, status
Units: X = [z (m), ydot (m/s)], p = [k (N/m), d (N s/m)]; slip u = [theta_td (rad),
rho_td (m), rho_lo (m)], tdslip u = [theta_td (rad), tau0 (N m), t_f (s)];
theta = [k (N/m), d (N s/m), m (kg)], c = [rho0 (m), m_leg (kg), g (m/s^2)].
Model constants: --mass [kg], --rho0 [m], --g [m/s^2]; update gain K_e --gain."""

EPILOG = """\
exit codes: 0 success; 2 bad input
example:    slipcas codegen --model slip --out build/slip_c && make -C build/slip_c && build/slip_c/example_main"""


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "codegen", help="export approx/exact maps, deadbeat and adaptive update as plain C (SI units)",
        description=DESCRIPTION, epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--model", choices=("slip", "tdslip"), required=True, help="hopper model")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (created if missing)")
    p.add_argument("--functions", default=None, metavar="F1,F2,...",
                   help="comma-separated subset of the functions above (default all)")
    add_model_arguments(p)
    p.add_argument("--gain", type=float, default=0.5, help="adaptation gain K_e of (3.8), in (0, 1] (default 0.5)")
    p.add_argument("--hop-liftoff", choices=("stopper", "force"), default="stopper",
                   help="liftoff event of the vertical-hop model (default stopper)")
    p.set_defaults(func=run)




def run(args) -> int:
    from slipcas.codegen import generate

    functions = None
    if args.functions is not None:
        functions = [f.strip() for f in args.functions.split(",") if f.strip()]
    try:
        model = model_from_args(args)
        out = generate(model, args.out, functions=functions, gain=args.gain, hop_liftoff=args.hop_liftoff)
    except (ValueError, OSError) as e:
        return fail("codegen", str(e))
    keys = ", ".join(e.key for e in out.exports)
    size = sum(f.stat().st_size for f in out.files)
    print(f"wrote {len(out.files)} files ({size / 1024:.0f} KiB) to {out.out_dir}: {keys}")
    print(f"build: make -C {out.out_dir} && {out.out_dir}/example_main")
    return 0
