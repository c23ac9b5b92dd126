"""Tests of the transient-chaos study (shimmy_fmu.analysis.chaos) and its figure — quick versions.

Known answers: the escape-rate estimators on exponential samples of known rate (with censoring);
the classification on sequences whose nature is known (periodic by construction, the chaotic
logistic map x → 4x(1−x)); the Hopf amplitude law (amplitude² ∝ l − l_cr near a Hopf point,
Hopf's theorem) for the section value of the unstable cycle.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from shimmy_fmu.analysis.chaos import (classify, escape_rate_lsq, escape_rate_mle, long_time_behaviour,
                                       poincare_study, survival, unstable_cycle_section)
from shimmy_fmu.equations import get_model
from shimmy_fmu.errors import ParameterError

MODEL = get_model("rigid-wheel")


def test_escape_rate_estimators_recover_known_rate_with_censoring():
    """Lifetimes T = 1 + Exp(κ = 0.5) censored at t_max = 8: above T₀ = 2 both estimators must give κ.

    n = 4000 samples; about 2400 lie above T₀, so the ML estimate has relative standard error
    1/√n_tail ≈ 2.3 %: tolerance 4 standard errors (10 %).  The least-squares fit of ln S is less
    efficient; 15 %.  The two must agree with each other to 15 %."""
    rng = np.random.default_rng(12345)
    kappa, t_max = 0.5, 8.0
    T = 1.0 + rng.exponential(1 / kappa, size=4000)
    cens = T > t_max
    T = np.minimum(T, t_max)
    k_ml, n = escape_rate_mle(T, cens, tail_start=2.0)
    k_ls = escape_rate_lsq(T, cens, tail_start=2.0)
    assert n > 1500
    assert abs(k_ml - kappa) < 0.10 * kappa
    assert abs(k_ls - kappa) < 0.15 * kappa
    assert abs(k_ml - k_ls) < 0.15 * kappa
    t, S = survival(T)
    assert np.all(np.diff(t) >= 0) and np.all(np.diff(S) < 0)


def test_escape_rate_ignoring_censoring_would_be_biased():
    """Sanity of the censoring term: heavy censoring (t_max = 3, κ = 0.5) — the ML estimate with the
    censored exposure stays within 10 % of κ, while treating censored lifetimes as ends would
    overestimate κ by more than 20 % (so the test can tell the difference)."""
    rng = np.random.default_rng(7)
    T = rng.exponential(2.0, size=4000)
    cens = T > 3.0
    T = np.minimum(T, 3.0)
    k_ml, _ = escape_rate_mle(T, cens)
    k_naive, _ = escape_rate_mle(T, np.zeros_like(cens))
    assert abs(k_ml - 0.5) < 0.05
    assert k_naive > 0.6


def test_classify_known_sequences():
    """Period-3 sequence → periodic, q = 3; logistic map r = 4 (chaotic, Lyapunov exponent ln 2) →
    irregular; captured → straight rolling; exactly repeating switch intervals → periodic stick-slip."""
    per = [(0.1 * k, "sliding", [5.0, 6.0, 7.5][k % 3]) for k in range(60)]
    c = classify(per, False, 6.0, window=4.0)
    assert c["behaviour"] == "periodic" and c["period_crossings"] == 3
    x, seq = 0.3, []
    for k in range(200):
        x = 4 * x * (1 - x)
        seq.append((0.1 * k, "rolling", 1.0 + x))
    assert classify(seq, False, 20.0, window=15.0)["behaviour"] == "irregular"
    assert classify([], True, 1.0, window=1.0)["behaviour"] == "straight rolling"
    # stick-slip: switch intervals alternate 1.35 s / 1.9 s exactly (periodic by construction), while
    # the section values are irregular -> periodic with a period of 2 switches, 3.25 s
    times = np.cumsum([0.3] + [1.35, 1.9] * 6)
    c = classify(seq, False, 20.0, window=15.0, events=[{"t": t} for t in times])
    assert c["behaviour"] == "periodic" and c["period_switches"] == 2
    assert c["period_s"] == pytest.approx(3.25, abs=1e-12)


def test_unstable_cycle_follows_hopf_amplitude_law():
    """Near the subcritical Hopf point l_cr = 0.15 m (Eq. 3) the unstable cycle's amplitude A obeys
    A² ∝ (l − l_cr) (Hopf's theorem), and its section value Ω_c = ω A with ω nearly constant, so
    Ω_c(0.152)²/Ω_c(0.151)² → 2.  Higher-order terms of the amplitude expansion are O(l − l_cr)
    relative (~1–2 % here) and the bisection resolution is 1e-3 rad/s: tolerance 5 %.  Below l_cr the
    origin is unstable and there is no cycle: NaN."""
    w1 = unstable_cycle_section(MODEL, MODEL.resolve({"l": 0.151}), lo=0.5, hi=10.0, n_bisect=14)
    w2 = unstable_cycle_section(MODEL, MODEL.resolve({"l": 0.152}), lo=0.5, hi=10.0, n_bisect=14)
    assert abs((w2 / w1) ** 2 - 2.0) < 0.1, (w1, w2)
    assert math.isnan(unstable_cycle_section(MODEL, MODEL.resolve({"l": 0.149}), lo=0.5, hi=10.0, n_bisect=2))


def test_poincare_study_quick_writes_as_it_goes(tmp_path, capsys):
    """Tiny study (3 initial conditions, 4 s): one JSON line per trajectory, a progress bar on stderr,
    JSON-ready result, section crossings with Ω > 0, lifetimes within [0, t_max], and the figure."""
    out = tmp_path / "runs.jsonl"
    r = poincare_study(MODEL, {"l": 0.156}, options={"n_initial": 3, "omega_range": [6.4, 7.0], "t_max": 4.0,
                                                     "out": str(out), "omega_cycle": 6.27, "rtol": 1e-6})
    lines = out.read_text().strip().splitlines()
    assert len(lines) == 3 and json.loads(lines[0])["omega0"] == pytest.approx(6.4)
    assert "poincare [" in capsys.readouterr().err
    d = r.to_dict()
    json.dumps(d)
    assert len(d["lifetimes"]) == 3 and all(0.0 <= t <= 4.0 for t in d["lifetimes"])
    assert r.map_pairs.shape[1] == 2 and r.map_pairs.shape[0] > 10 and np.all(r.map_pairs > 0)
    from shimmy_fmu.report.chaos_plots import plot_poincare
    png = tmp_path / "p.png"
    plot_poincare(r, str(png))
    assert png.stat().st_size > 1000 and png.read_bytes()[:4] == b"\x89PNG"


def test_long_time_behaviour_quick_and_errors():
    """A start inside the unstable cycle (Ω0 = 2 rad/s, the cycle crosses the section near 6.27
    rad/s) at l = 0.156 > l_cr = 0.15 (Eq. 3; straight rolling is stable and the Hopf is
    subcritical) must be classified "straight rolling", with evidence; bad inputs raise ParameterError."""
    rows = long_time_behaviour(MODEL, [2.0], {"l": 0.156}, options={"omega0": [2.0], "t_max": 3.0, "window": 2.0,
                                                                     "progress": False})
    assert len(rows) == 1 and rows[0]["behaviour"] == "straight rolling"
    assert "evidence" in rows[0] and rows[0]["mu_s"] == pytest.approx(2.0 * rows[0]["mu_d"])
    with pytest.raises(ParameterError, match=">= 1"):
        long_time_behaviour(MODEL, [0.5], options={"progress": False})
    with pytest.raises(ParameterError, match="options:"):
        poincare_study(MODEL, options={"bogus": 1})
    with pytest.raises(ParameterError, match="no unstable limit cycle"):  # l < l_cr = 0.15: no cycle
        poincare_study(MODEL, {"l": 0.149}, options={"progress": False})
