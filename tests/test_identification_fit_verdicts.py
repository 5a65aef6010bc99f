"""identify(): what the heights determine, mass uncertainty in the intervals, input types,
and every 'not identified' reason (issue 11, fit side).

Logs come from :func:`synthesize_hop_log` (its own scipy/numpy simulator, written apart
from the fit's CasADi model) or from ``tests/hoplog_reference.py`` (solve_ivp).
"""
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from slipcas.identification import IdentificationResult, identify, synthesize_hop_log
from slipcas.identification import fit as fitmod
from slipcas.identification.log_io import HopLog

sys.path.insert(0, str(Path(__file__).parent))
from hoplog_reference import make_case  # noqa: E402

RHO0, M_LEG = 0.225, 0.3
TRUTH = np.array([2350.0, 6.09, 2.58])
RES = 2 * math.pi * 1.67 / (2048 * 4 * 6)  # encoder count of the synthetic chain, m


def synth(n=4, seed=0, m_leg=M_LEG, **kw):
    return [synthesize_hop_log(m_leg=m_leg, apex0=0.36 + 0.02 * i, seed=seed * 10 + i, **kw)
            for i in range(n)]


@pytest.fixture(scope="module")
def logs():
    return synth(4, seed=3)


@pytest.fixture(scope="module")
def exact(logs):
    return identify(logs, rho0=RHO0, m_leg=M_LEG)


def half_widths(ci, v):
    return np.maximum(v - ci[:, 0], ci[:, 1] - v) / v


def test_ratios_always_reported_with_intervals(exact):
    kappa, delta, r = TRUTH[0] / TRUTH[2], TRUTH[1] / TRUTH[2], TRUTH[2] / (TRUTH[2] + M_LEG)
    for name, true in (("k/m", kappa), ("d/m", delta), ("r", r)):
        v, se, lo, hi = exact.ratios[name]
        assert lo < v < hi and se > 0
        assert lo <= true <= hi, (name, exact.ratios[name], true)
        assert abs(v - true) / true < 0.01
    assert exact.identified and exact.reasons == []
    assert exact.verdict.startswith("identified")


@pytest.mark.parametrize("sd", [0.015, 0.03])  # +-10 % as a 95 % range, and as one sd
def test_leg_mass_uncertainty_widens_absolute_not_ratio_intervals(logs, exact, sd):
    res = identify(logs, rho0=RHO0, m_leg=(M_LEG, sd))
    np.testing.assert_allclose(res.theta, exact.theta, rtol=1e-12)
    for name in ("k/m", "d/m", "r"):  # unchanged, to the last digit
        np.testing.assert_allclose(res.ratios[name], exact.ratios[name], rtol=1e-12)
    hw = half_widths(res.ci95, res.theta)
    assert np.all(hw >= 0.09), hw
    # the widening is the mass's: relative sd of log m_leg in quadrature with the fit's
    se_fit = np.log(exact.ci95[:, 1] / exact.ci95[:, 0]) / (2 * exact.t_quantile)
    se_tot = np.log(res.ci95[:, 1] / res.ci95[:, 0]) / (2 * res.t_quantile)
    np.testing.assert_allclose(se_tot, np.hypot(se_fit, sd / M_LEG), rtol=1e-9)
    assert np.all(res.ci95[:, 0] > 0)
    assert "m_leg" in res.summary() and f"{sd:g}" in res.summary()


def test_wrong_leg_mass_moves_estimates_inside_its_interval(logs):
    """A leg mass 10 % off moves k, d, m by 10 %; with sd 10 % the intervals cover the truth."""
    res = identify(logs, rho0=RHO0, m_leg=(1.1 * M_LEG, 0.1 * 1.1 * M_LEG))
    assert np.all(np.abs(res.theta / TRUTH - 1.1) < 0.02)
    assert np.all((res.ci95[:, 0] <= TRUTH) & (TRUTH <= res.ci95[:, 1]))


def test_damping_interval_stays_positive():
    """Apex heights only, two short logs: d poorly determined, interval still > 0."""
    res = identify(synth(2, seed=5), rho0=RHO0, m_leg=M_LEG, use_bottom=False)
    assert res.ci95[1, 0] > 0 and res.ratios["d/m"][2] > 0
    assert res.ci95[1, 1] / res.ci95[1, 0] > 1.1  # genuinely wide


def test_body_mass_given_with_sd(logs, exact):
    res = identify(logs, rho0=RHO0, m=(2.58, 0.129))  # 5 % sd, no leg mass given
    assert res.mass_reference == "m" and res.m == 2.58
    assert res.ci95[2, 0] < 2.58 * 0.91 and res.ci95[2, 1] > 2.58 * 1.09
    np.testing.assert_allclose(res.ratios["k/m"], exact.ratios["k/m"], rtol=1e-9)
    assert res.m_leg == pytest.approx(M_LEG, rel=0.02)  # implied by the fitted r
    assert abs(res.k / TRUTH[0] - 1) < 0.01


def test_no_leg_mass_ratio_only_and_mass_scales():
    logs = synth(3, seed=4, m_leg=0.0)
    res = identify(logs, rho0=RHO0, m_leg=0.0)
    assert res.ratios["r"][:2] == [1.0, 0.0]
    assert np.all(np.isnan(res.theta)) and res.identified
    assert "k/m" in res.verdict and "not separately identifiable" in res.verdict
    res_m = identify(logs, rho0=RHO0, m_leg=0.0, m=(2.58, 0.0258))
    assert res_m.k == pytest.approx(res.ratios["k/m"][0] * 2.58, rel=1e-9)
    assert half_widths(res_m.ci95, res_m.theta)[0] > 0.0196
    with pytest.raises(ValueError, match="m_leg"):
        identify(logs, rho0=RHO0, m_leg=(0.0, 0.01))


def test_input_types_give_the_same_fit(tmp_path):
    s = synth(2, seed=6)
    paths = [synthesize_hop_log(tmp_path / f"l{i}.csv", **{**x.params, "seed": x.params["seed"]}).path
             for i, x in enumerate(s)]
    ref = identify(paths, rho0=RHO0, m_leg=M_LEG)
    pd = pytest.importorskip("pandas")
    frames = [pd.read_csv(p, comment="#") for p in paths]
    variants = {
        "synthetic": s,
        "arrays": [(x.t, x.z) for x in s],
        "hoplogs": [HopLog.from_arrays(x.t, x.z, name=f"h{i}") for i, x in enumerate(s)],
        "frames": frames,
        "mixed": [paths[0], (s[1].t, s[1].z)],
    }
    for name, v in variants.items():
        res = identify(v, rho0=RHO0, m_leg=M_LEG)
        np.testing.assert_allclose(res.theta, ref.theta, rtol=1e-5, err_msg=name)
    one = identify((s[0].t, s[0].z), rho0=RHO0, m_leg=M_LEG)  # a (t, z) pair is one log
    assert one.n_logs == 1
    ms = identify([(x.t * 1e3, x.z) for x in s], rho0=RHO0, m_leg=M_LEG, time_unit="ms")
    np.testing.assert_allclose(ms.theta, ref.theta, rtol=1e-5)
    with pytest.raises(ValueError, match="logs"):
        identify([object()], rho0=RHO0, m_leg=M_LEG)


def test_json_round_trip_keeps_verdict_and_ratios(exact, tmp_path):
    back = IdentificationResult.from_json(exact.to_json(tmp_path / "r.json"))
    assert back.summary() == exact.summary()
    assert back.identified == exact.identified and back.reasons == exact.reasons
    assert back.ratios.keys() == exact.ratios.keys()
    for name, row in exact.ratios.items():  # [value, stderr, lo95, hi95]
        np.testing.assert_allclose(back.ratios[name], row, rtol=1e-12, err_msg=name)
    assert back.excluded == exact.excluded


def test_excluded_spans_in_result_summary_and_json():
    (t, z), truth = make_case("glitch", 3, write=False)
    res = identify((t, z), rho0=RHO0, m_leg=M_LEG)
    assert res.excluded, "the held start and the glitch must be reported"
    kinds = " ".join(e["reason"] for e in res.excluded)
    assert "held" in kinds and "glitch" in kinds
    for e in res.excluded:
        assert e["log"] == res.logs[0] and e["t_start"] <= e["t_end"]
    text = res.summary()
    assert "excluded from the fit" in text and "glitch" in text
    back = IdentificationResult.from_json(res.to_json())
    assert back.excluded == res.excluded and back.summary() == text
    g = [e for e in res.excluded if "glitch" in e["reason"]][0]
    tg = truth.spans_of("glitch")[0]
    assert abs(g["t_start"] - tg.t_start) < 0.02


def test_ipopt_and_lm_reach_the_same_optimum(logs, exact):
    ip = identify(logs, rho0=RHO0, m_leg=M_LEG, solver="ipopt")
    assert ip.solver["status"] == "Solve_Succeeded" and ip.identified
    np.testing.assert_allclose(ip.theta, exact.theta, rtol=1e-7)


# -- every reason for "not identified" ---------------------------------------------------
def held_start(s, hold=1.0, seed=0):
    """A raw held-start log: the robot held still at the release height, then let go."""
    i = np.searchsorted(s.t, s.apexes[0, 0])
    t, z = s.t[i:] - s.t[i], s.z[i:]
    dt = float(np.median(np.diff(t)))
    th = np.arange(-hold, 0, dt)
    rng = np.random.default_rng(seed)
    zh = np.round((s.apexes[0, 1] + 2e-4 * rng.standard_normal(th.size)) / RES) * RES
    return np.concatenate([th, t]) + hold, np.concatenate([zh, z])


@pytest.mark.parametrize("fit", ["heights", "trajectory"])
def test_held_start_gives_right_answer_or_not_identified(fit):
    """Prepended held phase (and the reference generator's raw held-start log): never a
    confident wrong answer such as m = 2e6 kg 'solved'."""
    logs = [held_start(x, seed=i) for i, x in enumerate(synth(3, seed=8, sample_rate=500.0))]
    ref_path, truth = make_case("held_release", 0)
    logs.append(fitmod.as_hop_logs(ref_path, **truth.read_options)[0])
    res = identify(logs, rho0=RHO0, m_leg=M_LEG, fit=fit)
    if res.identified:
        assert np.all(np.abs(res.theta / TRUTH - 1) < 0.02), res.summary()
    else:
        assert res.reasons and res.verdict.startswith("not identified")
        assert "NOT IDENTIFIED" in res.summary()
    assert not (res.identified and res.m > 10)


def _fail_status(status, success=False):
    orig = fitmod.Problem.solve

    def solve(self, *a, **k):
        out = orig(self, *a, **k)
        out.update(status=status, success=success)
        return out
    return solve


def test_ipopt_acceptable_is_not_identified(logs, monkeypatch):
    monkeypatch.setattr(fitmod.Problem, "solve", _fail_status("Solved_To_Acceptable_Level"))
    res = identify(logs, rho0=RHO0, m_leg=M_LEG, solver="ipopt")
    assert not res.identified
    assert any("Solved_To_Acceptable_Level" in r for r in res.reasons)
    assert math.isfinite(res.k)  # numbers kept for diagnosis


def test_no_convergence_is_not_identified(logs, monkeypatch):
    monkeypatch.setattr(fitmod.Problem, "solve", _fail_status("max_iter"))
    res = identify(logs, rho0=RHO0, m_leg=M_LEG)
    assert not res.identified and any("did not converge" in r for r in res.reasons)


def test_active_bound_is_not_identified(logs, monkeypatch):
    monkeypatch.setattr(fitmod, "PHI_BOUNDS", ((1.0, 800.0), (1e-6, 1e4), (1e-3, 1e4)))
    res = identify(logs, rho0=RHO0, m_leg=M_LEG)  # true k/m = 911 outside the box
    assert not res.identified
    assert any(r.startswith("k/m") and "bound" in r for r in res.reasons)


def test_no_leg_loss_in_the_data_is_not_identified():
    """Data without a stopper loss (r = 1) fitted with a leg mass: m/m_leg runs to the
    bound; the mass is then not determined - reported, not 'solved'."""
    res = identify(synth(3, seed=9, m_leg=0.0), rho0=RHO0, m_leg=M_LEG)
    assert not res.identified
    assert any("m/m_leg" in r for r in res.reasons)
    assert any("give m_leg = 0" in r for r in res.reasons)


def test_overview_file_names(exact, tmp_path):
    assert exact.overview_paths(tmp_path / "fit.png") == [
        tmp_path / f"fit_overview_{i}.png" for i in range(exact.n_logs)]
    with pytest.raises(IndexError, match="stride"):
        exact.plot(tmp_path / "fit.png", stride=exact.n_strides)


def test_residuals_far_above_noise_are_not_identified():
    """Every flight shifted by a random few mm (pushes the model does not know): apex
    residuals far above what the flight parabolas' noise explains."""
    rng = np.random.default_rng(1)
    logs = []
    for s in synth(3, seed=10):
        z = s.z.copy()
        fl = z > RHO0
        edges = np.flatnonzero(np.diff(fl.astype(int)) == 1)
        for e in edges:
            end = e + 1 + np.argmax(~fl[e + 1:]) if (~fl[e + 1:]).any() else z.size
            z[e + 1:end] += rng.normal(0, 3e-3)
        logs.append((s.t, z))
    res = identify(logs, rho0=RHO0, m_leg=M_LEG)
    assert not res.identified
    assert any("apex residuals" in r and "noise" in r for r in res.reasons), res.reasons
    assert res.noise["apex_ratio"] > fitmod.NOISE_RATIO_MAX


def test_single_outlier_stride_is_not_identified(logs):
    """One flight 1 % higher than ballistic from its liftoff (a push the segmentation
    cannot see: continuous at rho0, curvature within tolerance): the stride is named."""
    s = logs[0]
    z = s.z.copy()
    lo = hi = int(np.searchsorted(s.t, s.apexes[2, 0]))
    while z[lo - 1] > RHO0:
        lo -= 1
    while z[hi + 1] > RHO0:
        hi += 1
    z[lo:hi + 1] = RHO0 + (z[lo:hi + 1] - RHO0) * 1.01
    res = identify([(s.t, z)] + [(x.t, x.z) for x in logs[1:]], rho0=RHO0, m_leg=M_LEG)
    assert not res.identified
    assert any("misses its next apex" in r and "sd" in r for r in res.reasons), res.reasons


def test_too_few_strides_is_not_identified():
    s = synthesize_hop_log(m_leg=M_LEG, apex0=0.40, seed=12)
    end = np.searchsorted(s.t, s.apexes[2, 0] + 0.02)  # release + two hops: 2 strides
    res = identify((s.t[:end], s.z[:end]), rho0=RHO0, m_leg=M_LEG)
    assert res.n_strides == 2 and not res.identified
    assert any("only 2 stride" in r for r in res.reasons)


@pytest.mark.parametrize("kw,match", [
    (dict(m_leg=None), "m_leg"), (dict(m_leg=-0.1), "m_leg"), (dict(m_leg=(0.3, -1)), "m_leg"),
    (dict(m_leg=(0.3,)), "m_leg"), (dict(m=0.0), "m"), (dict(m="heavy"), "m"),
    (dict(rho0=float("nan")), "rho0"), (dict(g=0), "g"), (dict(cutoff=-1), "cutoff"),
    (dict(min_hop=float("inf")), "min_hop"), (dict(fit="apex"), "fit"),
    (dict(solver="newton"), "solver"), (dict(liftoff="late"), "liftoff"),
])
def test_bad_arguments_name_themselves(logs, kw, match):
    args = dict(rho0=RHO0, m_leg=M_LEG)
    args.update(kw)
    with pytest.raises(ValueError, match=match):
        identify(logs[:1], **args)


@pytest.mark.parametrize("limit,value,words", [
    ("ZETA_PLAUSIBLE", 1e-3, "damping ratio"),
    ("STANCE_TIME_MISMATCH", 0.0, "stance durations"),
    ("RATIO_SPAN_MAX", 1.0 + 1e-9, "not determined by these data"),
    ("MASS_RATIO_PLAUSIBLE", (0.02, 5.0), "m/m_leg"),
    ("MIN_STRIDES", 1000, "stride(s); need at least"),
])
def test_each_plausibility_check_can_fire(logs, monkeypatch, limit, value, words):
    """The checks that good data pass, each with its limit tightened until it must fire
    (true damping ratio 0.024, m/m_leg 8.6, measured and model stance times within 1 %)."""
    monkeypatch.setattr(fitmod, limit, value)
    res = identify(logs, rho0=RHO0, m_leg=M_LEG)
    assert not res.identified
    assert any(words in r for r in res.reasons), res.reasons
