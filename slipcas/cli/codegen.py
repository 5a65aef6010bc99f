"""``slipcas codegen``: export the apex-time controller as plain C (CasADi code generator).

Every argument is checked before any work; a bad one exits with code 2 and one line
naming it, and nothing is written. Exit codes: 0 written, 2 bad input.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
from pathlib import Path

from slipcas._lazy import lazy_import
from slipcas.cli._common import add_model_arguments, fail, model_from_args
from slipcas.cli._progress import add_progress_arguments, progress_mode
from slipcas.errors import SlipcasError
from slipcas.models.registry import model_class, model_names
from slipcas.progress import Stages

# the layers this command runs, loaded when first used: a bad argument is refused first
_codegen = lazy_import("slipcas.codegen")
_codegen_exports = lazy_import("slipcas.codegen.exports")
_codegen_firmware = lazy_import("slipcas.codegen.firmware")
_control_deadbeat_limits = lazy_import("slipcas.control.deadbeat.limits")

DESCRIPTION = """\
Write plain C99 (no dynamic memory, only libm) for one hopper model into OUT:
slipcas_<model>.c/.h (documented API with status codes and static work arrays),
slipcas_<model>_casadi.c/.h (CasADi's generated code), example_main.c (calls every
exported function once on this export's own inputs; with deadbeat, adaptive_update and a
map one adaptive stride), bench_main.c (timing in C), a Makefile that builds both for any
subset of functions, a README.md and slipcas_manifest.txt (what was written: a later
export into OUT removes the files of this one it does not write again, nothing else).

Functions (--functions, comma separated, default all but deadbeat_warm and the robot loop's):
  approx_map       (X, u, p) -> X_next, t_stride, status          AAS map
  approx_jac_p     (X, u, p) -> X_next, J = dX_next/dp, status
  deadbeat         (X, X_goal, p) -> u, status                    AAS inversion (fast_newton)
  deadbeat_warm    (X, X_goal, p, v_prev) -> u, v, status         the same, warm-started from
                   the previous call's v (NaN: from the energy seed)
  adaptive_update  (X, u, X_next, p_hat, bounds) -> p_new, e, J, ... status   update (3.8)
  exact_map        (X, u, p) -> X_next, t_stride, status          exact map (large C, ~1-4 MB)
  exact_jac_p      (X, u, p) -> X_next, J, status
  hop_stride       (h, theta, c) -> z_bottom, h_next, t_bottom, t_stride, status
  hop_jac_theta    (h, theta, c) -> y = [z_bottom, h_next], J = dy/dtheta, status
  apex_estimate    (t, y, z, n) -> X, cov, t_apex, status         apex from 128 flight samples
  exact_deadbeat   (X, X_goal, p) -> u, status                    exact-map inversion (fast_newton)
  exact_update     (X, u, X_next, p_hat, bounds) -> p_new, ... status   (3.8), exact predictor
  exact_step       (X, X_goal, X_last, u_last, p_hat, bounds) -> u, p_new, update_status, status
  rls_update, ekf_update  (X, u, X_next, R, R_X, p_hat, P, bounds, Q) -> p_new, P_new, ... status
Units: X = [z (m), ydot (m/s)], p = [k (N/m), d (N s/m)]; slip u = [theta_td (rad),
rho_td (m), rho_lo (m)], tdslip u = [theta_td (rad), tau0 (N m), t_f (s)];
theta = [k (N/m), d (N s/m), m (kg)], c = [rho0 (m), m_leg (kg), g (m/s^2)].
Model constants: --mass [kg], --rho0 [m], --g [m/s^2], --m-leg [kg] (leg mass: the stopper
collision (4.3)), --torque-profile (tdslip); update gain K_e --gain.
--precision single writes float code for a single-precision FPU (Cortex-M4F).
Deadbeat limits (model defaults if not given) and the fallback control it outputs with a
non-zero status are compiled in; --k/--d set the example's plant."""

EPILOG = """\
exit codes: 0 success; 2 bad input (nothing written)
example:    slipcas codegen --model slip --out build/slip_c && make -C build/slip_c && build/slip_c/example_main
            slipcas codegen --model tdslip --out build/td --tau-max 15 --fallback-control -0.25 0 0.12"""

#: option -> (DeadbeatLimits field, unit); which models use a field is the model's
#: ``deadbeat_limit_fields``
LIMIT_OPTIONS = {
    "--theta-min": ("theta_min", "rad"),
    "--theta-max": ("theta_max", "rad"),
    "--rho-min": ("rho_min", "m"),
    "--latch-margin": ("latch_margin", "m"),
    "--tau-max": ("tau_max", "N m"),
    "--t-f-min": ("t_f_min", "s"),
    "--t-f-max": ("t_f_max", "s"),
}
_LIMIT_HELP = {
    "theta_min": "smallest touchdown angle theta_td [rad] (default -pi/3)",
    "theta_max": "largest touchdown angle theta_td [rad] (default pi/6)",
    "rho_min": "shortest leg length: commanded lengths and at bottom [m] (default 0.6 rho0)",
    "latch_margin": "slip: latch length rho_lo above the bottom length by at least [m] (default 0.01 rho0)",
    "tau_max": "tdslip: largest |tau0| [N m] (default 20)",
    "t_f_min": "tdslip: shortest torque ramp t_f [s] (default 0.02)",
    "t_f_max": "tdslip: longest torque ramp t_f [s] (default 0.3)",
}


class _BadArgument(SlipcasError, ValueError):
    """A bad codegen option (the message names it)."""


def _number(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"must be finite, got {text}")
    return v


def register(subparsers) -> None:
    """Add the ``slipcas codegen`` subcommand and its options to the parser."""
    p = subparsers.add_parser(
        "codegen", help="export approx/exact maps, deadbeat and adaptive update as plain C (SI units)",
        description=DESCRIPTION, epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--model", choices=model_names(), required=True, help="hopper model")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (created if missing)")
    p.add_argument("--functions", default=None, metavar="F1,F2,...",
                   help="comma-separated subset of the functions above (default all but deadbeat_warm)")
    add_model_arguments(p)
    p.add_argument("--gain", type=_number, default=0.5,
                   help="adaptation gain K_e of (3.8), in (0, 1] (default 0.5)")
    p.add_argument("--max-rel-step", type=_number, default=0.5,
                   help="cap of one update step, relative to max(|p_hat|, [0, 1 N s/m]) (default 0.5)")
    p.add_argument("--hop-liftoff", choices=("stopper", "force"), default="stopper",
                   help="liftoff event of the vertical-hop model (default stopper)")
    p.add_argument("--precision", choices=("double", "single"), default="double",
                   help="arithmetic of the export: double (default; a Cortex-M7's double FPU, a PC) or single "
                        "(casadi_real = float, float math and literals, the single-precision tolerances: a "
                        "Cortex-M4F's FPU); function names are the same")
    g = p.add_argument_group("deadbeat limits and fallback (compiled into the deadbeat function)")
    for opt, (field, unit) in LIMIT_OPTIONS.items():
        g.add_argument(opt, type=_number, default=None, metavar=unit.replace(" ", "_").upper(),
                       dest=field, help=_LIMIT_HELP[field])
    g.add_argument("--fallback-control", type=_number, nargs=3, default=None, metavar=("THETA", "U2", "U3"),
                   help="control output with a non-zero deadbeat status: slip theta_td [rad] rho_td [m] "
                        "rho_lo [m] (default -0.2 rho0 rho0), tdslip theta_td [rad] tau0 [N m] t_f [s] "
                        "(default -0.25 0 0.1); finite, |theta_td| < pi/2")
    fw = p.add_argument_group("firmware harness (QEMU boards; make firmware, make firmware-run)")
    fw.add_argument("--firmware", choices=("mps2-an386", "mps2-an500"), default=None, metavar="BOARD",
                    help="also write a firmware harness for QEMU's mps2-an386 (Cortex-M4F) or mps2-an500 "
                         "(Cortex-M7): startup, linker script, firmware_main.c running the controller in a "
                         "closed loop against exact_map, per-call instruction counts (a lower bound of cycles)")
    fw.add_argument("--firmware-controller", choices=("aas", "exact"), default=None,
                    help="loop of the harness: aas (deadbeat + adaptive_update) or exact (exact_step); "
                         "default aas when those are exported, else exact")
    fw.add_argument("--firmware-strides", type=int, default=20, metavar="N",
                    help="strides of the harness' closed loop (default 20)")
    e = p.add_argument_group("example inputs (example_main.c, bench_main.c)")
    e.add_argument("--k", type=_number, default=None,
                   help="plant spring stiffness of the example [N/m] (default: mid Table 3.1/3.3 range, "
                        "scaled to --mass, --rho0, --g)")
    e.add_argument("--d", type=_number, default=None,
                   help="plant damping of the example [N s/m] (default likewise)")
    add_progress_arguments(p)
    p.set_defaults(func=run)

    def one_line_error(message: str):  # argparse's own errors: one line too, exit 2
        print(f"{p.prog}: error: {message} (see {p.prog} --help)", file=sys.stderr)
        raise SystemExit(2)

    p.error = one_line_error


def _check_out(text: str) -> Path:
    """The output folder: not a file; it or its nearest existing ancestor a folder we can
    write into (tried by creating a temporary file: os.access lies for root)."""
    out = Path(text)
    if text == "":
        raise _BadArgument("--out: empty folder name")
    if out.exists() and not out.is_dir():
        raise _BadArgument(f"--out {text}: is a file, not a folder")
    anc = out if out.exists() else out.absolute().parent
    while not anc.exists():
        anc = anc.parent
    if not anc.is_dir():
        raise _BadArgument(f"--out {text}: {anc} is a file, not a folder")
    try:
        fd, tmp = tempfile.mkstemp(prefix=".slipcas-probe-", dir=anc)
    except OSError as exc:
        raise _BadArgument(f"--out {text}: cannot write into {anc}: {exc.strerror or exc}") from None
    os.close(fd)
    os.unlink(tmp)
    return out


def _functions(args) -> list[str] | None:
    """--functions as a list of known keys (None: the default set)."""
    FUNCTIONS = _codegen.FUNCTIONS

    if args.functions is None:
        return None
    functions = [f.strip() for f in args.functions.split(",") if f.strip()]
    unknown = [f for f in functions if f not in FUNCTIONS]
    if unknown:
        raise _BadArgument(f"--functions: unknown {', '.join(unknown)}; known: {', '.join(FUNCTIONS)}")
    if not functions:
        raise _BadArgument("--functions: name at least one function")
    return functions


def _limits(args, model):
    """The deadbeat limits of the --theta-min ... options, checked against ``model``."""
    DeadbeatLimits = _control_deadbeat_limits.DeadbeatLimits

    given = {}
    for opt, (field, _unit) in LIMIT_OPTIONS.items():
        v = getattr(args, field)
        if v is None:
            continue
        if field not in model.deadbeat_limit_fields:
            models = [n for n in model_names() if field in model_class(n).deadbeat_limit_fields]
            raise _BadArgument(f"{opt}: applies to {' and '.join(models)} only, not {model.name}")
        given[field] = v
    limits = DeadbeatLimits(**given)
    try:
        limits.resolved(model)
    except ValueError as exc:  # "limits.theta_min ..." -> the option's name
        msg = str(exc)
        for opt, (field, _u) in LIMIT_OPTIONS.items():
            msg = msg.replace(f"limits.{field}", opt)
        raise _BadArgument(msg) from None
    return limits


def _example_p(args, model) -> list[float] | None:
    """The example plant's [k, d] from --k/--d (None: the export's defaults)."""
    if args.k is None and args.d is None:
        return None
    if args.k is not None and not args.k > 0:
        raise _BadArgument(f"--k: spring stiffness must be positive (N/m), got {args.k}")
    if args.d is not None and args.d < 0:
        raise _BadArgument(f"--d: damping must be non-negative (N s/m), got {args.d}")
    example_defaults = _codegen.example_defaults

    base = example_defaults(model)["p_true"]
    return [args.k if args.k is not None else base[0], args.d if args.d is not None else base[1]]


#: Functions each firmware controller needs.
_FIRMWARE_NEEDS = {"aas": {"deadbeat", "adaptive_update", "exact_map"}, "exact": {"exact_step", "exact_map"}}


def _check_firmware(args, functions: list[str] | None) -> None:
    """--firmware, --firmware-controller (resolved in ``args``), --firmware-strides."""
    DEFAULT_FUNCTIONS = _codegen.DEFAULT_FUNCTIONS

    if args.firmware is None:
        if args.firmware_controller is not None:
            raise _BadArgument("--firmware-controller: needs --firmware BOARD")
        return
    keys = set(functions) if functions is not None else set(DEFAULT_FUNCTIONS)
    ctl = args.firmware_controller
    if ctl is None:
        ctl = next((c for c in ("aas", "exact") if _FIRMWARE_NEEDS[c] <= keys), None)
        if ctl is None:
            raise _BadArgument("--firmware: --functions must include deadbeat, adaptive_update, exact_map (aas "
                               "controller) or exact_map, exact_step (exact controller)")
    if not _FIRMWARE_NEEDS[ctl] <= keys:
        raise _BadArgument(f"--firmware ({ctl} controller): --functions must include "
                           f"{', '.join(sorted(_FIRMWARE_NEEDS[ctl]))}")
    if not 1 <= args.firmware_strides <= 10_000:
        raise _BadArgument(f"--firmware-strides: must lie in [1, 10000], got {args.firmware_strides}")
    args.firmware_controller = ctl


def _checked(args):
    """Everything ``generate`` needs, checked (``_BadArgument`` naming the option)."""
    check_fallback_control = _codegen.check_fallback_control

    functions = _functions(args)
    out = _check_out(args.out)
    try:
        model = model_from_args(args)
    except ValueError as exc:
        raise _BadArgument(f"model constants (--mass, --rho0, --g, --m-leg, --torque-profile): {exc}") from None
    if not 0 < args.gain <= 1:
        raise _BadArgument(f"--gain: must lie in (0, 1], got {args.gain}")
    if not args.max_rel_step > 0:
        raise _BadArgument(f"--max-rel-step: must be positive, got {args.max_rel_step}")
    limits = _limits(args, model)
    fallback = None
    if args.fallback_control is not None:
        try:
            fallback = check_fallback_control(model, args.fallback_control)
        except ValueError as exc:
            raise _BadArgument(f"--fallback-control: {exc}") from None
    example_p = _example_p(args, model)
    _check_firmware(args, functions)
    return dict(model=model, out=out, functions=functions, limits=limits, fallback=fallback,
                example_p=example_p)


def run(args) -> int:
    """Run ``slipcas codegen`` with the parsed ``args``; return the exit code (0 done, 2 bad
    argument; docs/guide/cli.rst lists every code)."""
    generate = _codegen.generate
    GENERATE_STAGES = _codegen_exports.GENERATE_STAGES

    with Stages(["check", *GENERATE_STAGES, *(["firmware"] if args.firmware else [])], "codegen",
                enabled=progress_mode(args)) as bar:
        bar.stage("check")
        try:
            c = _checked(args)
        except _BadArgument as exc:
            bar.close()
            return fail("codegen", str(exc))
        try:
            out = generate(c["model"], c["out"], functions=c["functions"], gain=args.gain,
                           max_rel_step=args.max_rel_step, hop_liftoff=args.hop_liftoff, limits=c["limits"],
                           fallback_control=c["fallback"], example_p=c["example_p"], precision=args.precision,
                           on_stage=bar.stage)
        except (ValueError, OSError) as e:
            bar.close()
            return fail("codegen", str(e))
        if args.firmware is not None:
            write_firmware = _codegen_firmware.write_firmware

            bar.stage("firmware")
            try:
                write_firmware(out, args.firmware, controller=args.firmware_controller,
                               strides=args.firmware_strides)
            except (ValueError, OSError) as e:
                bar.close()
                return fail("codegen", f"--firmware: {e}")
    keys = ", ".join(e.key for e in out.exports)
    if args.precision == "single":
        keys += " (single precision)"
    size = sum(f.stat().st_size for f in out.files)
    print(f"wrote {len(out.files)} files ({size / 1024:.0f} KiB) to {out.out_dir}: {keys}")
    print(f"build: make -C {out.out_dir} && {out.out_dir}/example_main")
    if args.firmware is not None:
        print(f"firmware ({args.firmware}, {args.firmware_controller} controller): make -C {out.out_dir} firmware "
              f"firmware-run")
    return 0
