"""Plain-C export of the apex-time controller through CasADi's code generator.

:func:`generate` writes, for one model (``slip`` or ``tdslip``), into a folder:

* ``slipcas_<model>_casadi.c/.h`` -- CasADi's generated code (standard CasADi C API:
  ``f(arg, res, iw, w, mem)`` plus ``f_work`` etc.), no dynamic memory, only ``libm``;
* ``slipcas_<model>.c/.h`` -- a thin documented wrapper: one comment block per
  function (inputs, outputs, units, status codes, work-array sizes) and a convenience
  call ``slipcas_<model>_<fn>_eval(...)`` on static work arrays that returns the status;
* ``example_main.c`` (calls every exported function once on the export's own example
  inputs; with ``deadbeat``, ``adaptive_update`` and ``approx_map`` one adaptive stride),
  ``bench_main.c`` (ns per call, timed in C), a ``Makefile`` that builds both, and a
  ``README.md``;
* ``slipcas_manifest.txt`` -- the files slipcas wrote. A later export into the same
  folder removes the files of the earlier one that it does not write again (and only
  those: files slipcas did not write are never deleted).

The exported functions (keys of :data:`FUNCTIONS`):

``approx_map``
    ``(X, u, p) -> (X_next, t_stride, status)``: the AAS map.
``approx_jac_p``
    ``(X, u, p) -> (X_next, J, status)``: the AAS map and ``dX_next/dp``.
``deadbeat``
    ``(X, X_goal, p) -> (u, status)``: the AAS inversion of
    :class:`slipcas.control.Deadbeat` (``fast_newton``, energy seed); a non-zero status
    replaces ``u`` by a finite fallback control.
``deadbeat_warm`` (not exported by default: name it)
    ``(X, X_goal, p, v_prev) -> (u, v, status)``: the same inversion warm-started from the
    previous call's unknowns ``v`` (NaN: no previous call; the energy seed as in
    ``deadbeat``, also when the warm-started solve fails). Fewer Newton iterations per
    stride once the run settles.
``adaptive_update``
    ``(X, u, X_next, p_hat, bounds) -> (p_new, e, J, status, ...)``:
    :func:`slipcas.control.adaptive.update_law.update_function` (AAS predictor).
``exact_map``
    ``(X, u, p) -> (X_next, t_stride, status)``: the exact map (ESM).
``exact_jac_p``
    ``(X, u, p) -> (X_next, J, status)``.
``hop_stride``
    ``(h, theta, c) -> (z_bottom, h_next, t_bottom, t_stride, status)``: the vertical-hop
    stride model of :mod:`slipcas.identification.hop_model`.
``hop_jac_theta``
    ``(h, theta, c) -> (y, J, status)``: ``y = [z_bottom, h_next]`` and ``dy/dtheta``
    (for on-board least squares).
"""
from __future__ import annotations

import math
import os
import shutil
from pathlib import Path
from typing import Callable, Sequence

import casadi as ca
import numpy as np

from slipcas.backends.inline import inline_call
from slipcas.codegen import templates as T
from slipcas.codegen.c_text import single_c, strict_c
from slipcas.codegen.defaults import check_fallback_control, default_fallback_control, example_defaults
from slipcas.codegen.finite_guard import guard
from slipcas.codegen.robot_exports import ROBOT_FUNCTIONS, robot_example_inputs, robot_export
from slipcas.codegen.spec import (
    CODEGEN_OPTIONS,
    DEFAULT_FUNCTIONS,
    FUNCTIONS,
    MANIFEST,
    Export,
    GeneratedCode,
    Port,
    read_manifest,
)
from slipcas.control.adaptive.update_law import update_function
from slipcas.control.deadbeat.solver import Deadbeat
from slipcas.identification.hop_model import stride_function
from slipcas.models.base import HopperModel
from slipcas.precision import check_precision
from slipcas.vocabulary import renamed_argument

#: the C type of ``casadi_real`` per precision
C_REAL = {"double": "double", "single": "float"}

__all__ = ["build_exports", "generate", "example_inputs", "default_fallback_control",
           "example_defaults", "check_fallback_control"]

def _ports_apex(model) -> list[Port]:
    names, units = model.control_names, model.control_units
    udoc = ", ".join(f"{n} [{u}]" for n, u in zip(names, units))
    return [
        Port("X", (2, 1), "apex state [z (m), ydot (m/s)]"),
        Port("u", (3, 1), f"controls [{udoc}]"),
        Port("p", (2, 1), "parameters [k (N/m), d (N s/m)]"),
    ]


def _map_export(model, key: str, kind: str, approx_options: dict, exact_options: dict) -> Export:
    """The AAS or exact map: ``(X, u, p) -> (X_next, t_stride, status)``."""
    sym = ca.SX if kind == "approx" else ca.MX
    f = model.approx_map(**approx_options) if kind == "approx" else model.exact_map(**exact_options)
    X, u, p = sym.sym("X", 2), sym.sym("u", 3), sym.sym("p", 2)
    out = f(X=X, u=u, p=p)
    name = f"slipcas_{model.name}_{key}"
    fun = ca.Function(name, [X, u, p], [out["X_next"], out["t_stride"], out["status"]],
                      ["X", "u", "p"], ["X_next", "t_stride", "status"])
    label = "approximate analytic (AAS)" if kind == "approx" else "exact (ESM, RK8 + fast_newton events)"
    return Export(
        key, fun,
        f"The {label} apex-to-apex return map of the {model.name} model: next apex after one stride.",
        _ports_apex(model),
        [Port("X_next", (2, 1), "next apex [z (m), ydot (m/s)]"),
         Port("t_stride", (1, 1), "apex-to-apex time (s)")],
        "MAP",
    )


def _jac_export(model, key: str, kind: str, approx_options: dict, exact_options: dict) -> Export:
    """The map and its Jacobian with respect to ``p``: ``(X, u, p) -> (X_next, J, status)``,
    from the map's public Jacobian (``model.map(kind, **options).jacobian(("p",))``, the
    Function the adaptive predictors inline too)."""
    opts = approx_options if kind == "approx" else exact_options
    jac = model.map(kind, **opts).jacobian(("p",))
    sym = ca.SX if kind == "approx" else ca.MX
    X, u, p = sym.sym("X", 2), sym.sym("u", 3), sym.sym("p", 2)
    name = f"slipcas_{model.name}_{key}"
    Xn, J, _valid, status = inline_call(jac, [X, u, p])
    fun = ca.Function(name, [X, u, p], [Xn, ca.densify(J), status], ["X", "u", "p"], ["X_next", "J", "status"])
    label = "AAS" if kind == "approx" else "exact"
    return Export(
        key, fun,
        f"The {label} map of the {model.name} model and its Jacobian with respect to p (AD, exact for "
        "the discretised map).",
        _ports_apex(model),
        [Port("X_next", (2, 1), "next apex [z (m), ydot (m/s)]"),
         Port("J", (2, 2), "dX_next/dp, column-major: [dz/dk (m/(N/m)), dydot/dk ((m/s)/(N/m)), "
                           "dz/dd (m/(N s/m)), dydot/dd ((m/s)/(N s/m))]")],
        "MAP",
    )


def _deadbeat_export(model, approx_options: dict, limits, fallback_control) -> Export:
    db = Deadbeat(model, map="approx", limits=limits, map_options=approx_options)
    f = db.function()
    X, Xg, p = ca.MX.sym("X", 2), ca.MX.sym("X_goal", 2), ca.MX.sym("p", 2)
    u, status = f(X, Xg, p)
    fb = ca.DM(check_fallback_control(model, fallback_control))
    u_safe = ca.if_else(status == 0, u, fb)
    name = f"slipcas_{model.name}_deadbeat"
    fun = ca.Function(name, [X, Xg, p], [u_safe, status], ["X", "X_goal", "p"], ["u", "status"])
    L = db.limits
    names, units = model.control_names, model.control_units
    udoc = ", ".join(f"{n} [{u}]" for n, u in zip(names, units))
    lim = model.deadbeat_limits_text(L)
    fbs = ", ".join(f"{v:.6g}" for v in np.asarray(fb).ravel())
    return Export(
        "deadbeat", fun,
        f"Deadbeat control (3.1) of the {model.name} model by inverting the AAS map with fast_newton "
        "(at most 30 iterations), seeded by the energy balance as in slipcas.control.Deadbeat.",
        [Port("X", (2, 1), "current apex [z (m), ydot (m/s)]"),
         Port("X_goal", (2, 1), "goal apex [z* (m), ydot* (m/s)]"),
         Port("p", (2, 1), "parameter estimate [k (N/m), d (N s/m)]")],
        [Port("u", (3, 1), f"control [{udoc}]; with a non-zero status the fallback [{fbs}] (never NaN)")],
        "DEADBEAT",
        notes=[f"Limits: {lim}.", "No Ipopt fallback (not code-generatable): act on the status."],
    )


def _deadbeat_warm_export(model, approx_options: dict, limits, fallback_control) -> Export:
    db = Deadbeat(model, map="approx", limits=limits, map_options=approx_options)
    f = db.warm_function()
    n = db.n
    X, Xg, p, vp = ca.MX.sym("X", 2), ca.MX.sym("X_goal", 2), ca.MX.sym("p", 2), ca.MX.sym("v_prev", n)
    u, v, status, _warm = f(X, Xg, p, vp)
    fb = ca.DM(check_fallback_control(model, fallback_control))
    u_safe = ca.if_else(status == 0, u, fb)
    v_out = ca.if_else(status == 0, v, ca.DM.nan(n, 1))
    name = f"slipcas_{model.name}_deadbeat_warm"
    fun = ca.Function(name, [X, Xg, p, vp], [u_safe, v_out, status], ["X", "X_goal", "p", "v_prev"],
                      ["u", "v", "status"])
    names, units = model.control_names, model.control_units
    udoc = ", ".join(f"{n_} [{u_}]" for n_, u_ in zip(names, units))
    vdoc = ", ".join(model.deadbeat_unknowns)
    fbs = ", ".join(f"{x:.6g}" for x in np.asarray(fb).ravel())
    return Export(
        "deadbeat_warm", fun,
        f"Deadbeat control (3.1) of the {model.name} model as deadbeat, with Newton warm-started from the "
        "previous call's unknowns v_prev (the energy seed when v_prev holds a NaN or the warm-started solve "
        "fails), as slipcas.control.Deadbeat.warm_function.",
        [Port("X", (2, 1), "current apex [z (m), ydot (m/s)]"),
         Port("X_goal", (2, 1), "goal apex [z* (m), ydot* (m/s)]"),
         Port("p", (2, 1), "parameter estimate [k (N/m), d (N s/m)]"),
         Port("v_prev", (n, 1), f"the previous call's output v [{vdoc}]; NaN on the first stride")],
        [Port("u", (3, 1), f"control [{udoc}]; with a non-zero status the fallback [{fbs}] (never NaN)"),
         Port("v", (n, 1), f"the unknowns solved for [{vdoc}]: pass as the next call's v_prev (NaN with a "
                           "non-zero status, so the next call starts from the seed)")],
        "DEADBEAT",
        notes=[f"Limits: {model.deadbeat_limits_text(db.limits)}.",
               "No Ipopt fallback (not code-generatable): act on the status."],
    )


def _update_export(model, approx_options: dict, gain: float, max_rel_step: float, rcond: float) -> Export:
    f = update_function(model, predictor="approx", gain=gain, bounds=None, max_rel_step=max_rel_step,
                        rcond=rcond, approx_options=approx_options)
    # put status last (the wrapper returns it), keep every other output in order
    names = list(f.name_out())
    ins = [ca.MX.sym(f.name_in(i), f.sparsity_in(i)) for i in range(f.n_in())]
    outs = dict(zip(names, [ca.densify(o) for o in f.call(ins)]))
    order = [n for n in names if n != "status"] + ["status"]
    fun = ca.Function(f"slipcas_{model.name}_adaptive_update", ins, [outs[n] for n in order],
                      list(f.name_in()), order)
    docs = {
        "p_new": ((2, 1), "new estimate [k (N/m), d (N s/m)] (= p_hat when skipped)"),
        "e": ((2, 1), "prediction error X_next - X_pred (3.4) [m, m/s]; NaN if no prediction"),
        "J": ((2, 2), "dX_pred/dp at p_hat, column-major (see approx_jac_p)"),
        "X_pred": ((2, 1), "AAS prediction g(X, u, p_hat) [m, m/s]"),
        "cond": ((1, 1), "condition number of J diag(max(|p_hat|, 1)) (inf if singular, NaN if skipped)"),
        "damping": ((1, 1), "Levenberg damping used (0 for a plain step), relative units"),
        "step": ((2, 1), "applied change p_new - p_hat [N/m, N s/m]"),
        "limited": ((1, 1), "1 if the step was capped or clipped to the bounds"),
    }
    outputs = [Port(n, docs[n][0], docs[n][1]) for n in order if n != "status"]
    return Export(
        "adaptive_update", fun,
        f"One update (3.4)-(3.8) of the parameter estimate from a completed stride, AAS predictor, "
        f"gain K_e = {gain:g}, step cap {max_rel_step:g} relative, rcond {rcond:g}; the same guards as "
        "slipcas.control.AdaptiveController.observe (slipcas.control.adaptive.update_law).",
        [Port("X", (2, 1), "apex before the stride [z (m), ydot (m/s)]"),
         Port("u", (3, 1), "control applied (as for deadbeat)"),
         Port("X_next", (2, 1), "measured apex after the stride [z (m), ydot (m/s)]"),
         Port("p_hat", (2, 1), "current estimate [k (N/m), d (N s/m)]"),
         Port("bounds", (2, 2), "box of the estimate, column-major [k_min, d_min, k_max, d_max] "
                                "(N/m, N s/m); the controller's default is k in [0.01 k0, 100 k0], "
                                "d in [0, 100 max(d0, 1)]")],
        outputs,
        "UPDATE",
    )


def _hop_exports(liftoff: str, model_name: str) -> list[Export]:
    f = stride_function(liftoff)
    h, th, c = ca.SX.sym("h"), ca.SX.sym("theta", 3), ca.SX.sym("c", 3)
    zb, hn, valid, tb, ts = f(h, th, c)
    status = ca.if_else(valid == 1, 0, 1)
    ins = [Port("h", (1, 1), "apex height (m)"),
           Port("theta", (3, 1), "parameters [k (N/m), d (N s/m), m (kg)]"),
           Port("c", (3, 1), "constants [rho0 (m), m_leg (kg), g (m/s^2)]")]
    stride = ca.Function(f"slipcas_{model_name}_hop_stride", [h, th, c], [zb, hn, tb, ts, status],
                         ["h", "theta", "c"], ["z_bottom", "h_next", "t_bottom", "t_stride", "status"])
    y = ca.vertcat(zb, hn)
    jac = ca.Function(f"slipcas_{model_name}_hop_jac_theta", [h, th, c], [y, ca.densify(ca.jacobian(y, th)), status],
                      ["h", "theta", "c"], ["y", "J", "status"])
    what = f"liftoff = '{liftoff}'"
    return [
        Export("hop_stride", stride,
               f"Vertical-hop stride model (thesis 4.2.2, {what}): apex to next apex in closed form "
               "(bisection + Newton liftoff), for on-board identification.",
               ins,
               [Port("z_bottom", (1, 1), "lowest body height in stance (m)"),
                Port("h_next", (1, 1), "next apex height (m)"),
                Port("t_bottom", (1, 1), "touchdown to bottom (s)"),
                Port("t_stride", (1, 1), "apex to apex (s)")],
               "HOP"),
        Export("hop_jac_theta", jac,
               f"The vertical-hop stride model ({what}) and its Jacobian with respect to theta.",
               ins,
               [Port("y", (2, 1), "[z_bottom (m), h_next (m)]"),
                Port("J", (2, 3), "dy/dtheta, column-major: [dz_b/dk, dh/dk, dz_b/dd, dh/dd, dz_b/dm, dh/dm]")],
               "HOP"),
    ]


def build_exports(model, functions: Sequence[str] | None = None, approx_options: dict | None = None,
                  exact_options: dict | None = None, limits=None, fallback_control=None,
                  gain: float = 0.5, max_rel_step: float = 0.5, rcond: float = 1e-6,
                  hop_liftoff: str = "stopper", map_options: dict | None = None,
                  precision: str = "double") -> list[Export]:
    """The :class:`Export` objects of ``model`` (see :func:`generate` for the arguments)."""
    if map_options is not None:
        renamed_argument("build_exports", "map_options", "approx_options")
        approx_options = map_options if approx_options is None else approx_options

    keys = _check_functions(functions)
    _check_model(model)
    check_precision(precision)
    if approx_options is None:
        approx_options = dict(model.default_approx_options)
    # looped RK8 steps: identical numbers, ~10x less code (flash) and compile time
    exact_options = {"looped": True, **(exact_options or {})}
    if precision != "double":  # the tolerances of every solve and check chosen for float
        approx_options = {**approx_options, "precision": precision}
        exact_options = {**exact_options, "precision": precision}
    settings = dict(approx_options=approx_options, exact_options=exact_options, limits=limits,
                    fallback_control=fallback_control, gain=gain, max_rel_step=max_rel_step, rcond=rcond)
    out: list[Export] = []
    hop = None
    for key in FUNCTIONS:
        if key not in keys:
            continue
        if key in ("hop_stride", "hop_jac_theta"):
            hop = hop or {e.key: e for e in _hop_exports(hop_liftoff, model.name)}
            out.append(hop[key])
        else:
            out.append(_controller_export(model, key, **settings))
    fb = check_fallback_control(model, fallback_control)
    for e in out:  # status 0 means finite outputs; u, p_new, P_new finite on every status
        e.function = guard(e.function, e.status_table, model, fb)
    return out


#: Stages of :func:`generate`, as its ``on_stage`` reports them.
GENERATE_STAGES = ("build functions", "example inputs", "write C")


def _check_functions(functions: Sequence[str] | None) -> list[str]:
    """The keys to export (default :data:`DEFAULT_FUNCTIONS`); ValueError for an unknown
    key or none."""
    keys = list(DEFAULT_FUNCTIONS if functions is None else functions)
    unknown = [k for k in keys if k not in FUNCTIONS]
    if unknown:
        raise ValueError(f"functions: unknown {unknown}; known: {list(FUNCTIONS)}")
    if not keys:
        raise ValueError("functions must name at least one function")
    return keys


def _controller_export(model, key: str, approx_options: dict, exact_options: dict, limits, fallback_control,
                       gain: float, max_rel_step: float, rcond: float) -> Export:
    """The export of ``key``: a map, its Jacobian, a deadbeat, the update or a robot-loop
    function (the vertical-hop ones are :func:`_hop_exports`)."""
    if key in ("approx_map", "exact_map"):
        return _map_export(model, key, key.split("_")[0], approx_options, exact_options)
    if key in ("approx_jac_p", "exact_jac_p"):
        return _jac_export(model, key, key.split("_")[0], approx_options, exact_options)
    if key == "deadbeat":
        return _deadbeat_export(model, approx_options, limits, fallback_control)
    if key == "deadbeat_warm":
        return _deadbeat_warm_export(model, approx_options, limits, fallback_control)
    if key == "adaptive_update":
        return _update_export(model, approx_options, gain, max_rel_step, rcond)
    if key in ROBOT_FUNCTIONS:
        return robot_export(key, model, exact_options, limits, fallback_control, gain, max_rel_step, rcond)
    raise ValueError(f"functions: no export for {key!r}")


def generate(model, out_dir: str | os.PathLike, functions: Sequence[str] | None = None,
             approx_options: dict | None = None, exact_options: dict | None = None, limits=None,
             fallback_control: Sequence[float] | None = None, gain: float = 0.5,
             max_rel_step: float = 0.5, rcond: float = 1e-6, hop_liftoff: str = "stopper",
             example: bool = True, example_p: Sequence[float] | None = None,
             map_options: dict | None = None, precision: str = "double",
             on_stage: Callable[[str], None] | None = None) -> GeneratedCode:
    """Write the C export of ``model``'s controller functions into ``out_dir``.

    Parameters
    ----------
    model : HopperModel
        :class:`~slipcas.Slip` or :class:`~slipcas.TdSlip` (its ``m`` (kg), ``rho0`` (m) and
        ``g`` (m/s^2) are compiled in as constants).
    out_dir : path
        Folder to write (created if missing; existing files of the same names are replaced;
        files an earlier export listed in its :data:`MANIFEST` and this one does not write
        are removed; no other file is touched).
    functions : sequence of str, optional
        Keys of :data:`FUNCTIONS` (default all). Any subset builds with its ``Makefile``;
        with ``deadbeat``, ``adaptive_update`` and ``approx_map`` the example runs one
        adaptive stride (``exact_map`` as the plant when present).
    approx_options : dict, optional
        AAS options for the map, deadbeat and update (default: the
        model's :attr:`~slipcas.models.base.HopperModel.default_approx_options`).
    exact_options : dict, optional
        Exact-map options (``steps``, ``looped``; default ``looped=True``: the RK8 steps
        as a loop, identical results with about a tenth of the code of the unrolled map).
    map_options : dict, optional
        Deprecated name of ``approx_options`` (one release, with a ``DeprecationWarning``).
    limits : DeadbeatLimits, optional
        Deadbeat limits (model defaults otherwise).
    fallback_control : sequence of 3 floats, optional
        Control output by ``deadbeat`` when its status is non-zero
        (:func:`default_fallback_control`).
    gain, max_rel_step, rcond : float
        Adaptive update settings (as :class:`~slipcas.control.AdaptiveController`).
    hop_liftoff : {"stopper", "force"}
        Liftoff event of the vertical-hop model.
    example : bool
        Also write ``example_main.c``, ``bench_main.c``, ``Makefile`` and ``README.md``.
    example_p : sequence of 2 floats, optional
        ``[k (N/m), d (N s/m)]`` of the example's plant (:func:`example_defaults`).
    precision : {"double", "single"}
        The arithmetic of the export. ``"single"``: ``casadi_real`` is ``float`` throughout,
        math calls are the float ones (``sinf``, ...), literals are float (nothing is
        promoted to double: ``-Wdouble-promotion`` clean), and every solve's stopping rule
        and check uses the single-precision tolerances of :mod:`slipcas.precision` (each
        status means the same in both precisions). The function names are the same.
    on_stage : callable, optional
        Called with the name of each stage as it starts (:data:`GENERATE_STAGES`), e.g. to
        drive a progress bar.

    Raises
    ------
    ValueError
        For a bad argument (naming it), before anything is written; also when ``out_dir``
        is an existing file.

    Returns
    -------
    GeneratedCode
    """
    if map_options is not None:
        renamed_argument("generate", "map_options", "approx_options")
        approx_options = map_options if approx_options is None else approx_options
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ValueError(f"out_dir {out} is a file, not a folder")
    check_precision(precision)
    _check_settings(model, gain, max_rel_step, rcond, hop_liftoff, limits)
    stage = on_stage or (lambda _name: None)
    stage("build functions")
    exports = build_exports(model, functions, approx_options, exact_options, limits, fallback_control, gain,
                            max_rel_step, rcond, hop_liftoff, precision=precision)
    stage("example inputs")
    ex = example_inputs(model, exports, example_p, fallback_control, approx_options, limits) if example else None
    prefix = f"slipcas_{model.name}"
    gen = ca.CodeGenerator(f"{prefix}_casadi.c", {**CODEGEN_OPTIONS, "casadi_real": C_REAL[precision]})
    for e in exports:
        gen.add(e.function)
    work = {e.key: (e.function.sz_arg(), e.function.sz_res(), e.function.sz_iw(), e.function.sz_w())
            for e in exports}
    texts = {
        f"{prefix}.h": T.wrapper_header(model, exports, work),
        f"{prefix}.c": T.wrapper_source(model, exports, work),
    }
    if ex is not None:  # (example=True)
        texts["example_main.c"] = T.example_main(model, exports, ex)
        texts["bench_main.c"] = T.bench_main(model, exports, ex)
        texts["Makefile"] = T.makefile(model)
        texts["README.md"] = T.readme(model, exports, work)
    if precision == "single":  # float literals in the wrapper and examples too
        texts = {n: (single_c(t) if n.endswith((".c", ".h")) else t) for n, t in texts.items()}
    previous = read_manifest(out)
    out.mkdir(parents=True, exist_ok=True)
    tmp = out / f".{prefix}_tmp"
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir()
    files = []
    stage("write C")
    try:
        gen.generate(str(tmp) + os.sep)
        for ext in ("c", "h"):
            src = tmp / f"{prefix}_casadi.{ext}"
            text = strict_c(src.read_text())
            src.write_text(single_c(text) if precision == "single" else text)
            dst = out / src.name
            os.replace(src, dst)
            files.append(dst)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    for name, text in texts.items():
        path = out / name
        path.write_text(text)
        files.append(path)
    written = {f.name for f in files}
    for name in sorted(previous - written - {MANIFEST}):
        stale = out / name
        if stale.is_file() and not stale.is_symlink():
            stale.unlink()
    manifest = out / MANIFEST
    manifest.write_text("# files written by `slipcas codegen` (a later export removes those it does not\n"
                        "# write again; nothing else in this folder is touched)\n"
                        + "".join(f"{n}\n" for n in sorted(written)))
    files.append(manifest)
    return GeneratedCode(out, files, exports, work, model.name, ex, precision)


def _check_model(model) -> None:
    """The export needs a model with an AAS map (the on-board deadbeat and update)."""
    if not isinstance(model, HopperModel) or getattr(model, "approx_family", None) is None:
        raise ValueError(f"model must be a HopperModel with an AAS map (a Slip or TdSlip), got {model!r}")


def _check_settings(model, gain, max_rel_step, rcond, hop_liftoff, limits) -> None:
    """The scalar settings, checked before any work (ValueError naming the argument)."""
    _check_model(model)
    for name, v, ok, what in (
        ("gain", gain, lambda x: 0 < x <= 1, "lie in (0, 1]"),
        ("max_rel_step", max_rel_step, lambda x: x > 0, "be positive"),
        ("rcond", rcond, lambda x: 0 < x < 1, "lie in (0, 1)"),
    ):
        try:
            x = float(v)
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be a number, got {v!r}") from None
        if not (math.isfinite(x) and ok(x)):
            raise ValueError(f"{name} must {what}, got {v!r}")
    if hop_liftoff not in ("stopper", "force"):
        raise ValueError(f"hop_liftoff must be 'stopper' or 'force', got {hop_liftoff!r}")
    if limits is not None:
        limits.resolved(model)


def example_inputs(model, exports: Sequence[Export], p: Sequence[float] | None = None,
                   fallback_control: Sequence[float] | None = None, approx_options: dict | None = None,
                   limits=None) -> dict[str, list[float]]:
    """Every input ``example_main.c`` and ``bench_main.c`` use (:func:`example_defaults`
    plus ``bounds`` (the controller's default box for ``p_hat``, column-major), ``u0``
    (the control used when ``deadbeat`` is not exported: the Python AAS deadbeat's, else
    the fallback control), ``X_next0`` (the apex used when no map is exported) and the
    vertical-hop inputs ``h``, ``theta``, ``c``)."""
    d = example_defaults(model, p)
    ph = d["p_hat"]
    d["bounds"] = [0.01 * ph[0], 0.0, 100.0 * ph[0], 100.0 * max(ph[1], 1.0)]
    keys = {e.key for e in exports}
    u0 = check_fallback_control(model, fallback_control)
    X_next0 = list(d["X_goal"])
    needs_u = {"approx_map", "approx_jac_p", "exact_map", "exact_jac_p", "adaptive_update"}
    if keys & needs_u and "deadbeat" not in keys:
        try:
            db = Deadbeat(model, map="approx", limits=limits, map_options=_aas_options(model, approx_options))
            u0 = [float(v) for v in db(d["X"], d["X_goal"], ph)]
        except (ValueError, RuntimeError):  # InfeasibleGoal, StepError: keep the fallback
            pass
    if "adaptive_update" in keys and not keys & {"approx_map", "exact_map"}:
        out = model.approx_map(**_aas_options(model, approx_options))(X=d["X"], u=u0, p=d["p_true"])
        if int(out["status"]) == 0:
            X_next0 = [float(v) for v in np.asarray(out["X_next"]).ravel()]
    d["u0"], d["X_next0"] = u0, X_next0
    if "deadbeat_warm" in keys:  # the bench's warm start: the unknowns of this very stride (steady state)
        db = Deadbeat(model, map="approx", limits=limits, map_options=_aas_options(model, approx_options))
        try:
            d["v_warm"] = [float(v) for v in db.solve(d["X"], d["X_goal"], ph).command]
        except (ValueError, RuntimeError):
            d["v_warm"] = [math.nan] * db.n
    if keys & {"exact_deadbeat", "exact_step"}:  # the bench's warm start: the last stride's unknowns
        db = Deadbeat(model, map="exact", limits=limits, map_options={"looped": True})
        try:
            d["v_exact"] = [float(v) for v in db.solve(d["X"], d["X_goal"], ph).command]
        except (ValueError, RuntimeError):
            d["v_exact"] = [math.nan] * db.n
    rho0 = model.rho0
    d["h"] = [1.3 * rho0]
    d["theta"] = [d["p_true"][0], d["p_true"][1], model.m]
    d["c"] = [rho0, 0.0, model.g]
    d.update(robot_example_inputs(model, d))
    return d


def _aas_options(model, approx_options: dict | None) -> dict:

    return dict(model.default_approx_options if approx_options is None else approx_options)


