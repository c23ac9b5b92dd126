"""``stability_boundaries``' default grid against the string tyre's narrow low-speed lobes (issue 20).

Independent counts: (1) the unstable-root count by the argument principle (the certified spectrum of
:func:`shimmy_fmu.analysis.dde.roots.certified_spectrum`, not Stépán's counting formula that brackets the
crossings) at the midpoints between consecutive reported crossings and beyond the ends must change by
two (one pair) across every reported crossing; (2) a dense uniform scan of Stépán's count (20001 values,
cells of 1.5e-3 m/s, seven cells across the narrowest lobe found, v ≈ 0.208–0.219) gives the number of
crossings as the sum of |Δcount|/2.  The issue's case: a = 0.1, σ = 0.1, l = 0.3, c = 1e5, I_A = 1,
v ∈ [0.2, 30] (the old default of 201 uniform values found 6 of the 20).
"""

from __future__ import annotations

import warnings

import numpy as np

from shimmy_fmu.analysis import stability_boundaries
from shimmy_fmu.equations import get_model

P = {"a": 0.1, "sigma": 0.1, "l": 0.3, "c": 1e5, "I_A": 1.0}


def test_default_grid_finds_every_low_speed_lobe_of_the_string_tyre():
    from shimmy_fmu.analysis.dde.backend import _Problem, _counts
    from shimmy_fmu.analysis.dde.roots import certified_spectrum

    m = get_model("string-tyre")
    with warnings.catch_warnings():
        warnings.simplefilter("error")          # the adapted default grid warns about nothing
        b = stability_boundaries(m, "v", 0.2, 30.0, P)
    vs = [c.value for c in b.crossings]
    pr = _Problem(m, P, ("v",))
    dense = np.linspace(0.2, 30.0, 20001)
    counts = _counts([pr.dde({"v": v})[0] for v in dense], "counting")
    assert int(np.sum(np.abs(np.diff(counts)))) // 2 == len(vs) == 20
    probes = [0.2] + [0.5 * (x + y) for x, y in zip(vs, vs[1:])] + [30.0]
    cert = [certified_spectrum(pr.dde({"v": v})[0]).unstable_count for v in probes]
    assert all(abs(x - y) == 2 for x, y in zip(cert, cert[1:])), cert


def test_a_coarse_explicit_grid_is_warned_about():
    """n_grid = 201 misses lobes (6 crossings of 20): a RuntimeWarning says so, and the status too."""
    m = get_model("string-tyre")
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        b = stability_boundaries(m, "v", 0.2, 30.0, P, options={"n_grid": 201})
    assert len(b.crossings) < 20
    assert any("coarser than the lobe spacing" in str(x.message) for x in w)
    assert "coarser than the lobe spacing" in b.status
