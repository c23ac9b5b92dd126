"""Transient chaos of the rigid wheel (Stépán 1998, Sec. 3, Figure 3) at ``TRANSIENT_CHAOS_PARAMS``.

Equal masses (m_w = m_c = 2 kg, l_cr = 0.1225 m), l = 1.04 l_cr, μ_s/μ_d = 2.085.  Started just
outside the unstable cycle, the wheel spirals out in rolling, slides briefly, re-enters rolling
outside the cycle at a varying distance from it, spirals out again ... and finally re-enters inside
the cycle after a long slide and rolls straight.  The reference study (chaos.py docstring: 200
starts, t_max = 200 s) gives an exponential tail with κ ≈ 0.03–0.04 1/s.  This quick version runs
a small sample; its tolerances follow from the sample size (below).
"""

from __future__ import annotations

import json
import math

import numpy as np

from shimmy_fmu.analysis.chaos import TRANSIENT_CHAOS_PARAMS, escape_rate_lsq, escape_rate_mle, poincare_study

N_INITIAL, T_MAX, T0 = 10, 30.0, 5.0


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

    Tolerances (the run is deterministic, but chaos makes every lifetime depend on round-off, so a
    different platform draws a different sample from the same distribution): with n_tail
    uncensored lifetimes above T₀ the ML estimate has relative standard error 1/√n_tail (≈ 0.35 for
    the ≈ 8 here); the least-squares slope over the same points is correlated with it, so their
    difference is required to be below 2/√n_tail of the ML value (about 2 standard errors of one
    estimate), and both within a factor 3 of the reference κ = 0.035 1/s."""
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
    assert captured.sum() >= N_INITIAL // 3          # straight rolling is reached after a random time
    assert np.max(exc[captured]) >= 3                 # several spiral-out/slide/re-entry cycles before capture
    assert np.median(res.reentries) >= 4
    # not a smooth function of the start (as at FIG3_PARAMS): lifetimes go up and down along Ω₀
    d = np.diff(L)
    assert np.sum(d[1:] * d[:-1] < 0) >= 3
    assert np.max(L[captured]) > 3 * np.min(L[captured])
    assert n_tail >= 5
    assert abs(k_ml - k_ls) < 2.0 / math.sqrt(n_tail) * k_ml
    for k in (k_ml, k_ls):
        assert 0.035 / 3 < k < 0.035 * 3
