"""Comparing a Segmentation with the truth of tests/hoplog_reference.py (shared by tests)."""
from __future__ import annotations

import numpy as np

#: Excluded spans must be found to this, s (issue 11).
SPAN_TOL = 0.020
NON_HOPPING = ("held", "lift", "motion", "rest")


def merged(spans, gap=0.03):
    """Merge ``(t0, t1, kind)`` spans closer than ``gap`` s: ``[(t0, t1, {kinds})]``."""
    out = []
    for a, b, k in sorted(spans):
        if out and a <= out[-1][1] + gap:
            out[-1] = (out[-1][0], max(out[-1][1], b), out[-1][2] | {k})
        else:
            out.append((a, b, {k}))
    return out


def problems(seg, truth, min_hop=0.005, apex_tol=None, bottom_tol=None):
    """List of human-readable disagreements (empty when the segmentation is right)."""
    rho0 = truth.params["rho0"]
    noise = max(truth.noise, truth.resolution / np.sqrt(12))
    apex_tol = 2.0 * noise if apex_tol is None else apex_tol
    bottom_tol = 3.0 * noise if bottom_tol is None else bottom_tol
    bad = []
    found = merged([(e.t_start, e.t_end, e.kind) for e in seg.excluded
                    if e.kind in NON_HOPPING + ("small_hops",)])
    want = truth.merged_spans()
    for a, b, kinds in want:
        hits = [f for f in found if f[0] < b and f[1] > a]
        if len(hits) != 1:
            bad.append(f"truth {sorted(kinds)} {a:.3f}-{b:.3f} s matched by {len(hits)} exclusions")
            continue
        fa, fb, fk = hits[0]
        starts = [a]
        if "rest" in kinds:  # hops lower than min_hop precede the rest: the exclusion may
            starts = rest_starts(truth, a, min_hop)  # start at any ambiguous touchdown
        if min(abs(fa - x) for x in starts) > SPAN_TOL or abs(fb - b) > SPAN_TOL:
            bad.append(f"truth {sorted(kinds)} {a:.3f}-{b:.3f} s found as {fa:.3f}-{fb:.3f} s {sorted(fk)}")
        for k in kinds:
            if k in ("held", "rest") and k not in fk:
                bad.append(f"truth {k} in {a:.3f}-{b:.3f} s not labelled so ({sorted(fk)})")
            if k == "lift" and not fk & {"lift", "motion"}:
                bad.append(f"hand lift in {a:.3f}-{b:.3f} s not labelled ({sorted(fk)})")
    for f in found:
        if not any(f[0] < b and f[1] > a for a, b, _ in want):
            bad.append(f"spurious exclusion {f[0]:.3f}-{f[1]:.3f} s {sorted(f[2])}")
    glitches = [e for e in seg.excluded if e.kind == "glitch"]
    for gs in truth.spans_of("glitch"):
        if not any(abs(e.t_start - gs.t_start) <= SPAN_TOL for e in glitches):
            bad.append(f"glitch at {gs.t_start:.4f} s not found")
    if len(glitches) != len(truth.spans_of("glitch")):
        bad.append(f"{len(glitches)} glitches found, {len(truth.spans_of('glitch'))} true")
    # no stride spans an excluded part; apexes and bottoms within noise
    for s in seg.strides:
        for sp in truth.spans:
            ov = min(sp.t_end, s.t_next) - max(sp.t_start, s.t_apex)
            if ov > (0.0 if sp.kind == "glitch" else SPAN_TOL):
                bad.append(f"stride {s.t_apex:.3f}-{s.t_next:.3f} s overlaps {sp.kind} "
                           f"{sp.t_start:.3f}-{sp.t_end:.3f} s")
        for tt, hh, what in ((s.t_apex, s.h, "apex"), (s.t_next, s.h_next, "next apex")):
            i = int(np.argmin(np.abs(truth.apexes[:, 0] - tt)))
            if abs(hh - truth.apexes[i, 1]) > apex_tol or abs(tt - truth.apexes[i, 0]) > 0.005:
                bad.append(f"{what} at {tt:.3f} s: {1e3 * (hh - truth.apexes[i, 1]):+.3f} mm, "
                           f"{1e3 * (tt - truth.apexes[i, 0]):+.1f} ms from the truth")
        j = int(np.argmin(np.abs(truth.bottoms[:, 0] - s.t_bottom)))
        if abs(s.z_bottom - truth.bottoms[j, 1]) > bottom_tol:
            bad.append(f"bottom at {s.t_bottom:.3f} s: {1e3 * (s.z_bottom - truth.bottoms[j, 1]):+.3f} mm")
    # every clean true stride with both apexes clearly above min_hop is found
    ap = truth.apexes
    gl = [g.t_start for g in truth.spans_of("glitch")]
    gaps = [g for g in getattr(truth, "gaps", ())]
    for i in range(len(ap) - 1):
        t0, t1 = ap[i, 0], ap[i + 1, 0]
        if min(ap[i, 1], ap[i + 1, 1]) < rho0 + min_hop + 0.002:
            continue
        if any(t0 <= x <= t1 for x in gl):
            continue
        same_drop = not any(t0 < d["t_release"] <= t1 for d in truth.drops)
        if not same_drop:
            continue
        td = truth.touchdowns[(truth.touchdowns > t0) & (truth.touchdowns < t1)]
        lo = truth.liftoffs[(truth.liftoffs > t0) & (truth.liftoffs < t1)]
        if td.size and lo.size and any(a < g0 + dur and g0 < b for g0, dur in gaps
                                       for a, b in [(td[0], lo[0])]):
            continue
        if not any(abs(s.t_apex - t0) < 0.01 and abs(s.t_next - t1) < 0.01 for s in seg.strides):
            bad.append(f"true stride {t0:.3f}-{t1:.3f} s (apexes {ap[i, 1]:.4f}, {ap[i + 1, 1]:.4f} m) missed")
    if seg.n_sequences != len(truth.drops):
        bad.append(f"{seg.n_sequences} stride sequences, {len(truth.drops)} drops")
    return bad


def rest_starts(truth, t_rest, min_hop, delta=5e-4):
    """Touchdowns at which the exclusion before a rest may start: after the last apex at
    least ``min_hop`` above rho0, allowing ``delta`` (m) of apex error at the threshold."""
    rho0 = truth.params["rho0"]
    drop = max((d for d in truth.drops if d["t_release"] < t_rest), key=lambda d: d["t_release"])
    ap = truth.apexes[(truth.apexes[:, 0] >= drop["t_release"] - 1e-9) & (truth.apexes[:, 0] < t_rest)]
    h = np.append(ap[:, 1] - rho0, 0.0)
    out = []
    for i in range(len(ap)):
        if h[i] >= min_hop - delta and h[i + 1] < min_hop + delta:
            td = truth.touchdowns[truth.touchdowns > ap[i, 0]]
            out.append(float(td[0]) if td.size else t_rest)
    return out or [t_rest]
