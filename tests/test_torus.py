"""Quasi-periodic motion near the double-Hopf point P of the delay tyre (paper Sec. 5: two frequencies,
one somewhat above α, one about α/2).  Oracle: the two Hopf frequencies at P from the chart's
double-Hopf point (codim2_points: curve intersections and Newton on D(iω1) = D(iω2) = 0), an
analysis independent of the simulation of the exact contact memory that shows the torus."""

from __future__ import annotations

from shimmy_fmu.analysis.torus import torus_study


def test_torus_just_past_P_has_both_hopf_frequencies():
    """Just past P with both pairs unstable (4 unstable roots), the motion after 200 s keeps both
    frequencies: the two largest spectral peaks lie at P's ω/α ≈ 0.503 and 1.084 within 0.006 (the
    spectral resolution 2π/(200 s · α) ≈ 0.005 plus the offset from P, ~0.002), the smaller one at
    least 5 % of the larger (it does not die out), and a combination frequency 2ω2 − ω1 is among the
    peaks (within 0.01): a 2-torus, not a periodic orbit."""
    st = torus_study(t_end=400.0)
    assert st.status == "ok" and st.extra["unstable_roots"] == 4
    w1, w2 = st.P["omega1_over_alpha"], st.P["omega2_over_alpha"]
    assert round(w1, 3) == 0.503 and round(w2, 3) == 1.084
    top = sorted(st.peaks[:2])
    assert abs(top[0][0] - w1) < 0.006 and abs(top[1][0] - w2) < 0.006
    assert min(top[0][1], top[1][1]) > 0.05
    assert any(abs(w - (2 * top[1][0] - top[0][0])) < 0.01 for w, _ in st.peaks[2:])
