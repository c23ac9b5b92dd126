"""Transient chaos of the rigid wheel (Stépán 1998, Sec. 3, Figure 3) at ``TRANSIENT_CHAOS_PARAMS``.

Equal masses (m_w = m_c = 2 kg, l_cr = 0.1225 m), l = 1.04 l_cr, μ_s/μ_d = 2.085.  Started just
outside the unstable cycle, the wheel spirals out in rolling, slides briefly, re-enters rolling
outside the cycle at a varying distance from it, spirals out again ... and finally re-enters inside
the cycle after a long slide and rolls straight.  The reference study (chaos.py docstring: 200
starts, t_max = 200 s) gives an exponential tail with κ = 0.028 1/s.  This quick version runs
a small sample; its tolerances follow from the sample size (below).  It runs at the study's
default rtol = 1e-7, for which the parameter set was chosen: the position of the (narrow) window in
μ_s/μ_d moves with the tolerance (chaos.py docstring, caveat).
"""

from __future__ import annotations

import json
import math

import numpy as np

from shimmy_fmu.analysis.chaos import TRANSIENT_CHAOS_PARAMS, escape_rate_lsq, escape_rate_mle, poincare_study

N_INITIAL, T_MAX, T0 = 14, 36.0, 5.0
KAPPA_REF = 0.028  # 1/s, MLE of the 200-start reference study (chaos.py docstring)


def _excursions(events, min_duration=1.0):
    """Rolling phases longer than ``min_duration`` s (an outward spiral: a shimmy period is 0.13 s)."""
    n, t_prev, mode = 0, 0.0, "rolling"
    for ev in events:
        if mode == "rolling" and ev["t"] - t_prev > min_duration:
            n += 1
        t_prev, mode = ev["t"], ev["to"]
    return n


def test_transient_chaos_reentries_and_escape_rate(tmp_path):
    """Several re-entries into rolling before capture, scattered lifetimes, and an escape rate on
    which the two estimators agree.

    Tolerances.  The run is deterministic, but chaos makes every lifetime depend on round-off, so
    another platform draws another sample of the same distribution; the tolerances are therefore
    set by the sample size.  They are the 99 % points of a bootstrap from the 200-start reference
    lifetimes (κ_MLE = 0.028 1/s) for this design (14 starts, censored at 36 s, T₀ = 5 s):
    |ln(κ_LSQ/κ_MLE)| < 0.89 (tolerance ln 2.5 = 0.92) and κ_MLE in [0.010, 0.071] 1/s (tolerance
    κ_ref/3 .. 2.5 κ_ref); n_tail >= 5 in 97 % of such samples (required: >= 4).  With only
    ~8 tail lifetimes one estimate has a relative standard error ≈ 1/√8 ≈ 35 %, so a factor 2.5
    is what this sample can check; the reference study's two estimates agree to 7 %."""
    out = tmp_path / "runs.jsonl"
    res = poincare_study("rigid-wheel", TRANSIENT_CHAOS_PARAMS,
                         options={"n_initial": N_INITIAL, "t_max": T_MAX, "tail_start": T0, "progress": False,
                                  "out": str(out)})
    rows = [json.loads(line) for line in out.read_text().splitlines()]
    exc = np.array([_excursions(r["events"]) for r in rows])
    L, C = res.lifetimes, res.censored
    k_ml, n_tail = escape_rate_mle(L, C, T0)
    k_ls = escape_rate_lsq(L, C, T0)
    print(f"\nparameters: {TRANSIENT_CHAOS_PARAMS} (l_cr = {0.1 * math.sqrt(1.5):.6f} m), "
          f"Omega_c = {res.extra['omega_cycle']:.4f} rad/s")
    print(f"lifetimes (s): {np.round(L, 2).tolist()}  censored: {int(C.sum())}/{L.size} at {T_MAX:g} s")
    print(f"rolling re-entries: {res.reentries.tolist()}; outward spirals (> 1 s): {exc.tolist()}")
    print(f"escape rate above T0 = {T0:g} s: MLE {k_ml:.4f} 1/s (n_tail = {n_tail}), LSQ {k_ls:.4f} 1/s")

    captured = ~C
    assert captured.sum() >= 4                        # straight rolling is reached after a random time
    assert np.max(exc) >= 3 and np.max(exc[captured]) >= 2  # several spiral-out/slide/re-entry cycles
    assert np.median(res.reentries) >= 4
    # not a smooth function of the start (as at FIG3_PARAMS): lifetimes go up and down along Ω₀
    d = np.diff(L)
    assert np.sum(d[1:] * d[:-1] < 0) >= 3
    assert np.max(L) > 2 * np.min(L)
    assert n_tail >= 4
    assert abs(math.log(k_ls / k_ml)) < math.log(2.5)
    assert KAPPA_REF / 3 < k_ml < 2.5 * KAPPA_REF
