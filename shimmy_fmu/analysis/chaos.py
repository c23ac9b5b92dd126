r"""Transient chaos of the rolling/sliding wheel (Stépán 1998, Sec. 3, Figure 3).

Outside the unstable limit cycle of the subcritical Hopf bifurcation (l slightly above
l_cr = R √(3 m_w/(2 m_c)), Eq. 3) a rolling trajectory spirals outwards until the force needed for
rolling exceeds μ_s N (condition 4); the wheel slides (Eq. 5), which is strongly dissipative, and
re-enters rolling somewhere.  If it re-enters inside the unstable cycle it decays to straight
rolling; otherwise it spirals out again.  :func:`poincare_study` measures this over many initial
conditions, :func:`long_time_behaviour` classifies the long-time behaviour for several friction
ratios μ_s/μ_d.

Definitions used here:

* *Poincaré section*: ψ = 0 crossed with ψ̇ = Ω > 0 (in either mode); the 1-D map is the pair
  (Ω_k, Ω_{k+1}) of successive crossings (Figure 3, right).  Pairs with both crossings in rolling
  are flagged ``rolling``.
* *initial conditions*: on the ψ̇ axis of the section, (ψ, Ω, p) = (0, Ω₀, 0) in rolling, Ω₀
  evenly spread over ``omega_range`` (outside the unstable cycle, inside the rolling region).
* *capture*: ``capture_count`` (default 3) consecutive rolling crossings, decreasing and below
  (1 − ``capture_margin``)·Ω_c, where Ω_c is the section value of the unstable cycle of rolling
  (found by bisection, :func:`unstable_cycle_section`; inside it rolling decays).  The
  *lifetime* of the transient is the time of the last rolling re-entry (sliding → rolling switch)
  before the capture; a trajectory not captured by ``t_max`` is *censored* at ``t_max``.
* *escape rate* κ, from the exponential tail S(T) = P(lifetime > T) ∝ e^{−κT} above
  ``tail_start`` T₀ (default: the median lifetime):
  (1) maximum likelihood with censoring, κ̂ = (number of uncensored lifetimes > T₀) /
  Σ_{T_i > T₀} (min(T_i, t_max) − T₀) (the exponential distribution's MLE; memorylessness makes the
  tail above T₀ exponential with the same κ);
  (2) least squares of ln S against T at the sorted uncensored lifetimes above T₀ (slope −κ).
  Both estimate the same κ; their agreement is a check that the tail really is exponential.

Long runs write one JSON line per initial condition to ``options["out"]`` as they finish, and
show a progress bar on stderr (plain text).

**What we found for our parameters** (defaults of ``rigid-wheel``: m_c = 2 kg, m_w = 3 kg,
R = 0.1 m, s = 2000 N/m, v = 1 m/s, no damping, so l_cr = 0.15 m; rtol 1e-7; Stépán 1991's values
were not available to us).  The unstable cycle's section value Ω_c is 2.64, 3.68, 5.14, 6.27,
7.21 rad/s at l = 0.151, 0.152, 0.154, 0.156, 0.158 (Ω_c² doubles from 0.151 to 0.152: Hopf's
amplitude law).  The cycle lies inside the rolling region (force needed on it 0.84 μ_s N at
l = 0.156, μ_s = 0.8) only for l <~ 0.158; at v = 3 m/s it does not (the wheel slides at once).
At l = 0.156, μ_s = 0.8, starting just outside the cycle (Ω₀ ∈ [6.35, 7.3] rad/s):

* μ_s/μ_d = 1.25, 1.5, 1.6: a stable *fast stick–slip* cycle (one stick and one slip phase in
  every shimmy period, ≈ 0.07 s; period 1 on the section) coexists with the straight rolling;
* 1.7: a stick–slip motion of period 16 crossings;
* 1.8: an *irregular* (chaotic-looking) stick–slip motion: no recurrence better than 7e-3 over
  40 s, ~900 switches at irregular intervals — a candidate chaotic attractor outside the cycle;
* 1.9, 1.95, 2.0, 2.01, 2.02: *stick–slip* motions: a slide of ≈ 1.1 s, re-entry into rolling
  just outside the unstable cycle, a slow spiral out (≈ 15 s at 2.0, ≈ 23 s at 2.02, growing as
  the re-entry point approaches the cycle), stick limit, slide ...; none of 16 (ratio 2.0, 80 s)
  or 2 × 8 (2.01, 2.02, 120 s) trajectories reached straight rolling, and the rolling phases vary
  by only ±0.2 s: nearly periodic, not chaotic;
* >= 2.05 (up to 4): one slide, re-entry *inside* the cycle, straight rolling; the lifetime is a
  smooth, decreasing function of Ω₀ (2.1–16 s at ratio 2.35), not an exponential distribution.

Other caster lengths (μ_s = 0.8, one or two starts each, 60–80 s): at l = 0.158 every ratio 1.8–2.2
ends in straight rolling after one slide; at l = 0.153 (Ω_c = 4.44 rad/s) the stick–slip motions
persist to larger ratios: fast periodic stick–slip at 1.8, a period-2-switch stick–slip (3.7 s)
at 2.0, period-4-switch orbits (period doubling) at 2.2 and 2.3 (one start at 2.2 irregular
within 80 s), period-2-switch orbits of ≈ 9.6 s at 2.35–2.5, ≈ 20 s at 2.7; no start reached
straight rolling within 80 s.

So the paper's transient chaos at μ_s ≈ 2 μ_d was **not** reproduced with these parameters: the
sliding phase is so dissipative that the re-entry point depends smoothly (and contractingly) on
where rolling was left, and the stick–slip orbit meets the unstable cycle between ratios 2.02 and
2.05 instead of scattering re-entries across it.  ``FIG3_PARAMS`` (ratio 2) is where the map has
the Figure-3 structure (slow spiral along the diagonal, a jump down through sliding); the escape
rate there is undetermined (all runs censored), and the study reports that in ``status``.

**Second search: other parameters; transient chaos found** (helper H3c).  Short runs first:
l = 1.04 l_cr, three starts Ω₀ ∈ [1.02, 1.3] Ω_c, t_max = 20 s, ratios μ_s/μ_d = 1.8, 2.0, 2.2,
one parameter changed from the defaults at a time (30 settings × 3 starts = 90 runs):

=========================  ===================================================================
changed                    seen
=========================  ===================================================================
m_w/m_c = 0.5 (m_w = 1)    captured after 19–48 fast stick–slip re-entries, lifetime 2.5–5.4 s,
                           increasing smoothly with Ω₀
m_w/m_c = 1 (m_w = 2)      1.8: one start stick–slip, two captured after 3 re-entries (1.5, 2.1 s);
                           2.0: captured after 1–6 re-entries, 2.2–3.2 s; 2.2: stick–slip
                           (5–8 re-entries, censored)
m_w/m_c = 3 (m_w = 6)      all censored (stick–slip, 0–45 re-entries in 20 s)
s = 500 N/m                all censored (stick–slip, 14–72 re-entries)
s = 8000 N/m               one slide, then straight rolling; lifetime 3.7–6.4 s, smooth in Ω₀
v = 0.3, 0.5 m/s           all censored (slow outward spirals, stick–slip; 0–84 re-entries)
v = 2 m/s                  captured after 10–19 re-entries; lifetime 3.9–5.9 s, smooth in Ω₀
μ_s = 0.5                  one slide, then straight rolling (2.9–6.3 s, smooth)
μ_s = 1.2                  all censored (stick–slip, 1–230 re-entries)
=========================  ===================================================================

Damping kills the effect (4 starts each, 40 s, at the set below with ratio 2.085): d_psi = 0.001
or 0.005 N m s, or d_p = 1 N s/m: Ω_c grows to 8.5, 12.0, 20.1 rad/s, one or a few fast slips, then
straight rolling after 1.0–1.9 s, smooth in Ω₀; at the defaults (l = 0.156, ratio 2), d_p = 2 or
d_psi = 0.005 likewise (one start with d_p = 2 stopped early, at t = 1.01 s; not examined further).

Equal masses m_w = m_c = 2 kg (l_cr = 0.12247 m) refined (8–12 starts, 40–60 s): at l = 1.04 l_cr,
ratio 1.9: smooth short lifetimes (1.2–2.5 s; one start stick–slip); 2.0: 1.75–8.9 s, mostly smooth
in Ω₀; 2.05 and 2.07: 3.4–11 s, not monotone in Ω₀, but a single outward spiral (60 starts at 2.07,
60 s: all captured, 0.4–20.8 s: the initial slides put the wheel back at a varying distance from the
cycle, the spiral time sets the lifetime, then one long slide (1.61 s) lands inside); 2.08: 4.7–26 s,
1–3 outward spirals; 2.085: 13–48 s, 1–10 outward spirals, 2 of 10 censored at 60 s; 2.09 and 2.1:
all censored (persisting stick–slip).  At l = 1.03 l_cr (ratio 2.0) all 8 stayed on stick–slip for
40 s, at 1.05 l_cr all were captured after 1.9–3.0 s (smooth).

``TRANSIENT_CHAOS_PARAMS`` (m_w = m_c = 2 kg, l = 0.12739 m = 1.0401 l_cr, μ_s = 0.8,
μ_d = 0.3837, ratio 2.085; Ω_c = 7.381 rad/s) shows the paper's picture: rolling spirals out from
near the cycle (1355 such phases > 1 s in the run below: median 3.8 s, 90 % within 3.4–10.2 s,
max 25.8 s), brief stick–slip, re-entry *outside* the cycle at a varying distance,
another spiral ..., until a slide of 1.61 s lands inside the cycle (199 of the 200 captures
below).  200 starts evenly over
[7.516, 9.579] rad/s (two interleaved grids of 100, t_max = 200 s, rtol 1e-7): all 200 captured;
lifetime min 0.41, quartiles 13.7 / 27.1 / 50.8 s, mean 38.6 s, standard deviation 37.6 s (≈ the
mean, as for an exponential), max 194.5 s; histogram (20 s bins from 0) 83, 48, 33, 15, 6, 5, 2, 4,
1, 3; outward spirals (rolling phases > 1 s) per start: median 4, max 36 (1 start 0, 44 with 1, 29
with 2, 126 with 3 or more); lifetimes along Ω₀ change direction at 130 of 198 interior points
(2/3 for an independent sequence); escape rate above T₀ = 5 s: κ_MLE = 0.0279 ± 0.0020 1/s
(188 tail events), κ_LSQ = 0.0260 1/s; above the median (27.1 s): 0.0271 and 0.0251 1/s.  The
survival S(T) at 20, 40, 60, 100, 150 s is 0.585, 0.345, 0.180, 0.075, 0.025 against
e^{−κ(T−5)} = 0.658, 0.377, 0.216, 0.071, 0.018.  The window in the ratio is narrow (between ≈ 2.07
and 2.09 at this l); mean lifetimes grow towards its upper end.

*Caveat: the window's position depends on the integration tolerance* (through the stick threshold
``slip_tol`` = min(1e3·rtol, 1e-4)·v of :mod:`.simulate`).  At rtol = 1e-8 (atol 1e-10) the same set
gives mostly single-spiral transients (24 starts, 120 s: all captured, 1.9–24 s, κ_MLE = 0.131,
κ_LSQ = 0.133 1/s), and so do ratios 2.09, 2.10 (12 starts each); at 2.11, 2.115, 2.12, 2.15 the
starts stay on a stick–slip orbit with rolling phases of 4.0–4.4 s (80 s); in between, at ratio
2.1075 (μ_d = 0.379597), the multi-re-entry transients reappear (8 starts, 80 s: lifetimes 0.55, 7.3,
21.8, 25.8, 38.1, 53.7, 74.4 s and one censored; 3–18 rolling phases of ≈ 4.0 s before the
capturing slide of 1.89 s; κ_MLE = 0.023, κ_LSQ = 0.022 1/s above 5 s, n_tail = 6).  At
rtol = 1e-9 (6 starts, 60 s each) ratios 2.105 and 2.1075 give single-spiral transients (1.3–43 s,
all captured) and 2.115, 2.12 the stick–slip orbit (rolling phases 4.07/4.14 s); at 2.11 and
2.1125 the multi-re-entry transients are back (2.11: 4.9–46 s, 1–10 rolling phases; 2.1125: 29.6,
49.2, 54.6 s and 3 of 6 censored at 60 s, 4–12 phases, most of them ≈ 4.07 s, i.e. repeats of the
stick–slip orbit lingering before escape).  The window moves from ≈ 2.085 (rtol 1e-7) to ≈ 2.1075
(1e-8) and ≈ 2.11–2.1125 (1e-9): the shift shrinks, so it seems to converge.  The duration of the
capturing slide is not converged either (same ratio 2.105: 1.89 s at 1e-8, 1.68 s at 1e-9; 2.1075:
1.89 s and 1.75 s): the end of a long slide (the stick) is found at a tolerance-dependent time,
which probably is what moves the window.  So the
transient chaos is a property of the hybrid model just below the ratio where the stick–slip orbit
disappears, but that ratio, and with it κ at a fixed parameter set, is not converged in rtol;
compare escape rates only at the same tolerance (``TRANSIENT_CHAOS_PARAMS`` are for rtol 1e-7).
"""

from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from shimmy_fmu.equations import Model, get_model
from shimmy_fmu.errors import ParameterError
from shimmy_fmu.runtime.integrator import Event

from .results import jsonable
from .simulate import HybridSimulator, _options, is_rolling_sliding


# ------------------------------------------------------------------------------------------------
# escape-rate estimators (pure statistics; tested on samples with a known rate)
# ------------------------------------------------------------------------------------------------
def escape_rate_mle(lifetimes: Sequence[float], censored: Sequence[bool] | None = None,
                    tail_start: float = 0.0) -> tuple[float, int]:
    """Maximum-likelihood escape rate of the exponential tail above ``tail_start``.

    Args:
        lifetimes: observed lifetimes (censored ones at their censoring time).
        censored: True where the lifetime is only a lower bound.
        tail_start: T₀; only lifetimes above it enter.

    Returns:
        ``(rate, n_events)``; rate is NaN if no uncensored lifetime exceeds T₀.
    """
    T = np.asarray(lifetimes, dtype=float)
    c = np.zeros(T.shape, bool) if censored is None else np.asarray(censored, bool)
    sel = T > tail_start
    n = int(np.sum(sel & ~c))
    exposure = float(np.sum(T[sel] - tail_start))
    return (n / exposure if n and exposure > 0 else math.nan), n


def escape_rate_lsq(lifetimes: Sequence[float], censored: Sequence[bool] | None = None,
                    tail_start: float = 0.0) -> float:
    """Least-squares escape rate: slope of ln S(T) over the sorted uncensored lifetimes above T₀.

    S is the empirical survival P(lifetime > T) of the whole sample (censored lifetimes count as
    surviving to their censoring time); plotting positions S_i = (n − i − 0.5)/n (Hazen).
    """
    T = np.asarray(lifetimes, dtype=float)
    c = np.zeros(T.shape, bool) if censored is None else np.asarray(censored, bool)
    order = np.argsort(T)
    T, c = T[order], c[order]
    n = T.size
    S = (n - np.arange(n) - 0.5) / n
    sel = (T > tail_start) & ~c
    if np.sum(sel) < 3:
        return math.nan
    slope = np.polyfit(T[sel], np.log(S[sel]), 1)[0]
    return float(-slope)


def survival(lifetimes: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """Empirical survival function: sorted lifetimes and S(T) = P(lifetime > T) (Hazen positions)."""
    T = np.sort(np.asarray(lifetimes, dtype=float))
    n = T.size
    return T, (n - np.arange(n) - 0.5) / max(n, 1)


# ------------------------------------------------------------------------------------------------
@dataclass
class PoincareResult:
    """Outcome of :func:`poincare_study`.

    Attributes:
        lifetimes: transient lifetime per initial condition (s); ``censored`` marks lower bounds.
        escape_rate, escape_rate_lsq: the two estimates of κ (1/s) above ``tail_start``.
        map_pairs: (Ω_k, Ω_{k+1}) of successive section crossings, all trajectories.
        map_rolling: True where both crossings were in rolling.
        omega0: the initial Ω₀ of each trajectory; ``reentries``: rolling re-entries per trajectory;
        ``outcome``: "straight rolling" or "censored".
    """

    model: str
    parameters: dict[str, float]
    omega0: np.ndarray
    lifetimes: np.ndarray
    censored: np.ndarray
    reentries: np.ndarray
    outcome: list[str]
    map_pairs: np.ndarray
    map_rolling: np.ndarray
    escape_rate: float
    escape_rate_lsq: float
    tail_start: float
    n_tail: int
    t_max: float
    status: str = "ok"
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict:
        d = {"model": self.model, "parameters": self.parameters, "omega0": self.omega0,
             "lifetimes": self.lifetimes, "censored": self.censored, "reentries": self.reentries,
             "outcome": self.outcome, "map_pairs": self.map_pairs, "map_rolling": self.map_rolling,
             "escape_rate": self.escape_rate, "escape_rate_lsq": self.escape_rate_lsq,
             "tail_start": self.tail_start, "n_tail": self.n_tail, "t_max": self.t_max, "status": self.status}
        d.update(self.extra)
        return jsonable(d)


class _Progress:
    """A plain-text progress bar on stderr (no dependency)."""

    def __init__(self, total: int, label: str, enabled: bool):
        self.total, self.label, self.enabled = total, label, enabled
        self.t0 = time.time()
        self.done = 0

    def update(self, note: str = "") -> None:
        self.done += 1
        if not self.enabled:
            return
        frac = self.done / max(self.total, 1)
        el = time.time() - self.t0
        eta = el / frac - el if frac > 0 else 0.0
        bar = "#" * int(30 * frac)
        sys.stderr.write(f"\r{self.label} [{bar:<30}] {self.done}/{self.total} {el:6.0f}s eta {eta:5.0f}s {note:<24}")
        if self.done >= self.total:
            sys.stderr.write("\n")
        sys.stderr.flush()


_STUDY_DEFAULTS: dict[str, Any] = {
    "n_initial": 100, "omega_range": None, "t_max": 40.0, "rtol": 1e-7, "atol": 1e-9, "capture_count": 3,
    "capture_margin": 0.02, "omega_cycle": None,
    "tail_start": None, "out": None, "progress": True, "max_crossings": 4000,
}


def _study_options(options: Mapping[str, Any] | None, defaults: dict) -> dict:
    opts = dict(defaults)
    bad = [k for k in (options or {}) if k not in defaults]
    if bad:
        raise ParameterError(f"unknown option '{bad[0]}'; options: {', '.join(defaults)}")
    opts.update(options or {})
    return opts


def _check_model(model: Model | str) -> Model:
    m = get_model(model) if isinstance(model, str) else model
    if not is_rolling_sliding(m):
        raise ParameterError(f"model {m.name} has no rolling/sliding modes; the Poincaré study needs a model "
                             f"like rigid-wheel (modes rolling with stick_margin, sliding with slip_speed)")
    return m


def unstable_cycle_section(model: Model, values: Mapping[str, float], lo: float = 0.1, hi: float = 100.0,
                           n_bisect: int = 18, t_settle: float = 1.0, t_run: float = 2.0) -> float:
    """Ω where the unstable limit cycle of rolling crosses the section ψ = 0, ψ̇ > 0 (bisection).

    Rolling only (no switching): from (0, Ω₀, 0) the section values decrease after the fast real
    mode has settled (``t_settle``) if Ω₀ is inside the cycle and increase if outside; Ω_c is the
    boundary, to (hi − lo)/2^n_bisect.  Returns NaN if there is no boundary in [lo, hi] (e.g. l < l_cr,
    where the straight rolling itself is unstable).
    """
    sim = HybridSimulator(model, values, None, _options({"switching": False, "rtol": 1e-8, "atol": 1e-10,
                                                          "event_samples": False, "singular_tol": 0.2}))
    ev = {"rolling": (Event("section", lambda t, x: x[0], +1, False),)}

    def grows(w0: float) -> bool:
        run = sim.run(0.0, np.array([0.0, w0, 0.0]), "rolling", t_run, extra_events=ev)
        om = [(h.t, h.x[1]) for _, h in run["hits"]]
        late = [w for t, w in om if t >= t_settle]
        if run["status"] != "ok" or len(late) < 2:
            return True  # ran off to the singular surface: outside
        return late[-1] > late[0]

    if grows(lo) or not grows(hi):
        return math.nan
    for _ in range(n_bisect):
        mid = 0.5 * (lo + hi)
        if grows(mid):
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


def trajectory(sim: HybridSimulator, omega0: float, t_max: float, omega_cycle: float, capture_count: int = 3,
               capture_margin: float = 0.02, max_crossings: int = 4000, x0: Sequence[float] | None = None) -> dict:
    """One run from (ψ, Ω, p) = (0, Ω₀, 0) in rolling, stopped at capture or ``t_max``.

    Capture: ``capture_count`` consecutive rolling section crossings, each below
    (1 − ``capture_margin``)·Ω_c and decreasing (inside the unstable cycle, rolling decays).

    Returns:
        dict with ``crossings`` [(t, mode, Ω)], ``events``, ``lifetime``, ``captured``, ``reentries``,
        ``status``, ``t_end``.
    """
    crossings: list[tuple[float, str, float]] = []
    state = {"n": 0, "captured": False}
    limit = (1.0 - capture_margin) * omega_cycle if math.isfinite(omega_cycle) else -math.inf

    def on_event(mode, hit):
        crossings.append((float(hit.t), mode, float(hit.x[1])))
        ok = (mode == "rolling" and crossings[-1][2] < limit and len(crossings) >= 2
              and crossings[-2][1] == "rolling" and crossings[-1][2] < crossings[-2][2])
        state["n"] = state["n"] + 1 if ok else 0
        if state["n"] >= capture_count:
            state["captured"] = True
            return True
        return len(crossings) >= max_crossings

    evs = {m: (Event("section", lambda t, x: x[0], +1, False),) for m in sim.fns}
    x_init = np.array([0.0, omega0, 0.0] if x0 is None else x0, dtype=float)
    run = sim.run(0.0, x_init, "rolling", t_max, extra_events=evs, on_event=on_event)
    reentries = [ev["t"] for ev in run["events"] if ev["to"] == "rolling"]
    captured = state["captured"]
    lifetime = (reentries[-1] if reentries else 0.0) if captured else t_max
    return {"crossings": crossings, "events": run["events"], "lifetime": float(lifetime), "captured": captured,
            "reentries": len(reentries), "status": run["status"] if not captured else "ok", "t_end": run["t"]}


def poincare_study(model: Model | str = "rigid-wheel", params: Mapping[str, float] | None = None, *,
                   options: Mapping[str, Any] | None = None) -> PoincareResult:
    """Transient lifetimes and the 1-D Poincaré map over many initial conditions (Figure 3).

    Args:
        model: a rolling/sliding model (``rigid-wheel``) or its name.
        params: parameter overrides on top of ``FIG3_PARAMS`` (the values where the study was run).
        options: ``n_initial`` (100), ``omega_range`` ([lo, hi] rad/s of Ω₀; default
            [1.02, 1.3]·Ω_c, just outside the unstable cycle), ``omega_cycle`` (Ω_c; default
            :func:`unstable_cycle_section`), ``capture_margin`` (0.02), ``t_max`` (40 s),
            ``rtol`` (1e-7), ``atol`` (1e-9), ``capture_count`` (3), ``tail_start`` (default: median
            lifetime), ``out`` (JSON-lines file, one line per trajectory, written as they finish),
            ``progress`` (True: progress bar on stderr), ``max_crossings`` (4000 per trajectory).

    Returns:
        :class:`PoincareResult`.

    Raises:
        ParameterError: for a model without rolling/sliding modes, unknown options or a bad range.
    """
    m = _check_model(model)
    o = _study_options(options, _STUDY_DEFAULTS)
    values = m.resolve({**FIG3_PARAMS, **dict(params or {})})
    omega_c = float(o["omega_cycle"]) if o["omega_cycle"] is not None else unstable_cycle_section(m, values)
    rng = o["omega_range"]
    if rng is None:
        if not math.isfinite(omega_c):
            raise ParameterError(f"no unstable limit cycle of rolling found (l = {values.get('l')!r}; it exists for "
                                 f"l slightly above l_cr, Eq. 3); give l > l_cr or the option 'omega_range'")
        rng = (1.02 * omega_c, 1.3 * omega_c)
    if not (len(rng) == 2 and 0 < rng[0] < rng[1]):
        raise ParameterError(f"option 'omega_range' = {rng!r} must be [lo, hi] with 0 < lo < hi (rad/s)")
    n = int(o["n_initial"])
    if n < 1:
        raise ParameterError(f"option 'n_initial' = {n} must be >= 1")
    sim = HybridSimulator(m, values, None, _options({"rtol": o["rtol"], "atol": o["atol"], "event_samples": False}))
    omega0 = np.linspace(rng[0], rng[1], n) if n > 1 else np.array([0.5 * (rng[0] + rng[1])])
    lifetimes, censored, reent, outcome, pairs, proll = [], [], [], [], [], []
    statuses = set()
    bar = _Progress(n, "poincare", bool(o["progress"]))
    fh = open(o["out"], "a") if o["out"] else None
    try:
        for k, w0 in enumerate(omega0):
            tr = trajectory(sim, float(w0), float(o["t_max"]), omega_c, int(o["capture_count"]),
                            float(o["capture_margin"]), int(o["max_crossings"]))
            lifetimes.append(tr["lifetime"])
            censored.append(not tr["captured"])
            reent.append(tr["reentries"])
            outcome.append("straight rolling" if tr["captured"] else "censored")
            if tr["status"] != "ok" and not tr["status"].startswith("stopped by the caller"):
                statuses.add(tr["status"].split(":")[0])
            cr = tr["crossings"]
            for a, b in zip(cr[:-1], cr[1:]):
                pairs.append((a[2], b[2]))
                proll.append(a[1] == "rolling" and b[1] == "rolling")
            if fh is not None:
                fh.write(json.dumps(jsonable({"index": k, "omega0": w0, "lifetime": tr["lifetime"],
                                              "captured": tr["captured"], "reentries": tr["reentries"],
                                              "crossings": cr, "events": tr["events"], "status": tr["status"],
                                              "parameters": values})) + "\n")
                fh.flush()
            bar.update(f"T={tr['lifetime']:.2f}{'+' if not tr['captured'] else ''}")
    finally:
        if fh is not None:
            fh.close()
    L, C = np.array(lifetimes), np.array(censored)
    T0 = float(o["tail_start"]) if o["tail_start"] is not None else float(np.median(L[~C] if np.any(~C) else L))
    k_mle, n_tail = escape_rate_mle(L, C, T0)
    k_lsq = escape_rate_lsq(L, C, T0)
    status = "ok"
    if np.all(C):
        status = (f"no trajectory reached straight rolling within t_max = {o['t_max']:g} s: the motion outside "
                  f"the unstable cycle persists (classify it with long_time_behaviour); raise t_max to look for "
                  f"escapes")
    elif n_tail < 10:
        status = (f"only {n_tail} lifetimes above tail_start={T0:.3g} s: the escape rate is poorly determined; "
                  f"raise n_initial or lower tail_start")
    if statuses:
        status = (status + "; " if status != "ok" else "") + "some runs stopped early: " + "; ".join(sorted(statuses))
    return PoincareResult(m.name, values, omega0, L, C, np.array(reent), outcome,
                          np.array(pairs).reshape(-1, 2), np.array(proll, bool), k_mle, k_lsq, T0, n_tail,
                          float(o["t_max"]), status, {"omega_range": list(rng), "omega_cycle": omega_c, "options": {
                              k: v for k, v in o.items() if k != "out"}})


_BEHAVIOUR_DEFAULTS: dict[str, Any] = {
    "omega0": None, "t_max": 60.0, "rtol": 1e-7, "atol": 1e-9, "capture_count": 3, "capture_margin": 0.02,
    "window": 12.0,
    "period_tol": 1e-3, "max_period": 24, "progress": True, "out": None, "hold": "mu_s", "max_crossings": 20000,
}


def classify(crossings: Sequence[tuple[float, str, float]], captured: bool, t_end: float, window: float,
             period_tol: float = 1e-3, max_period: int = 24, events: Sequence[Mapping] = ()) -> dict:
    """Long-time behaviour from the section crossings (and mode switches) of one run.

    Rules, in order: captured (monotone decay inside the unstable cycle) → "straight rolling";
    the crossings of the last ``window`` seconds repeat, Ω_{k+q} = Ω_k to ``period_tol`` relative
    (to max |Ω|) for some q <= ``max_period`` → "periodic" (period q crossings); the intervals
    between the last mode switches repeat with some period q_e <= 8 switches to ``period_tol``
    relative (the last two periods agree) → "periodic" (stick–slip, period q_e switches); otherwise
    → "irregular".  The evidence (recurrence errors, values) is returned with the verdict.
    """
    if captured:
        return {"behaviour": "straight rolling", "evidence": "monotone decay on the section inside the cycle"}
    w = [c[2] for c in crossings if c[0] >= t_end - window]
    if len(w) < 4:
        return {"behaviour": "undetermined", "evidence": f"only {len(w)} section crossings in the last {window} s"}
    w = np.array(w)
    scale = float(np.max(np.abs(w)))
    devs = []
    for q in range(1, min(max_period, len(w) // 2) + 1):
        dev = float(np.max(np.abs(w[q:] - w[:-q]))) / scale
        devs.append(dev)
        if dev < period_tol:
            return {"behaviour": "periodic", "period_crossings": q, "deviation": dev, "omega_orbit": w[-q:].tolist(),
                    "evidence": f"Ω on the section repeats every {q} crossings to {dev:.1e} (relative)"}
    ts = np.array([float(e["t"]) for e in events])
    if ts.size >= 6:
        d = np.diff(ts)
        for q in range(1, 9):
            if d.size < 2 * q:
                break
            tail = d[-2 * q:]  # the last two periods must agree
            dev = float(np.max(np.abs(tail[q:] - tail[:-q]))) / max(float(np.max(tail)), 1e-300)
            if dev < period_tol:
                return {"behaviour": "periodic", "period_switches": q, "deviation": dev,
                        "switch_intervals": tail[-q:].tolist(), "period_s": float(np.sum(tail[-q:])),
                        "evidence": f"stick-slip: the intervals between switches repeat every {q} switches to "
                                    f"{dev:.1e} (relative), period {np.sum(tail[-q:]):.4g} s"}
    best = min(devs) if devs else math.nan
    return {"behaviour": "irregular", "min_deviation": best, "omega_values": w.tolist(),
            "switch_times": ts.tolist()[-12:],
            "evidence": f"no period <= {max_period} crossings or <= 8 switches; best recurrence {best:.2e} (relative)"}


def long_time_behaviour(model: Model | str = "rigid-wheel", ratios: Sequence[float] = (1.5, 2.0, 3.0),
                        params: Mapping[str, float] | None = None, *,
                        options: Mapping[str, Any] | None = None) -> list[dict]:
    """Long-time behaviour outside the unstable cycle for several friction ratios μ_s/μ_d.

    The coefficient named by ``options["hold"]`` ("mu_s", default: the rolling region stays the same)
    keeps its parameter value and the other follows from the ratio.  Each ratio is run
    from each Ω₀ in ``options["omega0"]`` (default 1.05 and 1.2 times the cycle's Ω_c) for
    ``t_max`` s and classified by :func:`classify` ("straight rolling", "periodic", "irregular").

    Returns:
        one dict per (ratio, Ω₀): ``ratio``, ``mu_s``, ``mu_d``, ``omega0``, ``behaviour``, evidence,
        ``n_switches``, ``t_end``.

    Raises:
        ParameterError: for a model without rolling/sliding modes or a ratio < 1.
    """
    m = _check_model(model)
    o = _study_options(options, _BEHAVIOUR_DEFAULTS)
    base = {**FIG3_PARAMS, **dict(params or {})}
    if o["hold"] not in ("mu_s", "mu_d"):
        raise ParameterError(f"option 'hold' = {o['hold']!r} must be 'mu_s' or 'mu_d' (the coefficient kept fixed)")
    held = float(m.resolve(base)[o["hold"]])
    bad = [r for r in ratios if not r >= 1.0]
    if bad:
        raise ParameterError(f"friction ratio mu_s/mu_d = {bad[0]!r} must be >= 1 (static friction >= dynamic)")
    out = []
    bar = _Progress(len(ratios) * len(o["omega0"] or [0, 0]), "behaviour", bool(o["progress"]))
    fh = open(o["out"], "a") if o["out"] else None
    try:
        for r in ratios:
            mu_s, mu_d = (held, held / r) if o["hold"] == "mu_s" else (held * r, held)
            values = m.resolve(dict(base, mu_s=mu_s, mu_d=mu_d))
            sim = HybridSimulator(m, values, None, _options({"rtol": o["rtol"], "atol": o["atol"],
                                                             "event_samples": False}))
            omega_c = unstable_cycle_section(m, values)
            om0 = o["omega0"] or ([1.05 * omega_c, 1.2 * omega_c] if math.isfinite(omega_c) else [5.0])
            for w0 in om0:
                tr = trajectory(sim, float(w0), float(o["t_max"]), omega_c, int(o["capture_count"]),
                                float(o["capture_margin"]), int(o["max_crossings"]))
                cl = classify(tr["crossings"], tr["captured"], tr["t_end"], float(o["window"]),
                              float(o["period_tol"]), int(o["max_period"]), tr["events"])
                row = {"ratio": r, "mu_s": mu_s, "mu_d": mu_d, "omega0": w0, "omega_cycle": omega_c, **cl,
                       "n_switches": len(tr["events"]), "t_end": tr["t_end"], "status": tr["status"]}
                out.append(row)
                if fh is not None:
                    fh.write(json.dumps(jsonable(row)) + "\n")
                    fh.flush()
                bar.update(f"{r:g}: {cl['behaviour']}")
    finally:
        if fh is not None:
            fh.close()
    return jsonable(out)


# The Figure-3 setting explored (module docstring): l slightly above l_cr = 0.15 m, mu_s = 2 mu_d.
FIG3_PARAMS: dict[str, float] = {"l": 0.156, "mu_s": 0.8, "mu_d": 0.4}

# Where the rigid wheel does show the transient chaos of Figure 3 (module docstring, last paragraph):
# equal masses m_w = m_c = 2 kg (l_cr = R √1.5 = 0.122474 m), l = 0.12739 m = 1.0401 l_cr,
# mu_s/mu_d = 0.8/0.3837 = 2.085, just below the ratio (2.09) at which all starts stayed on
# stick-slip motions for 40 s; other parameters at the rigid-wheel defaults (R = 0.1 m, s = 2000 N/m, v = 1 m/s,
# no damping).  Use with poincare_study(params=TRANSIENT_CHAOS_PARAMS) at rtol 1e-7 (the study's
# default): at rtol 1e-8 the window moves to mu_s/mu_d ≈ 2.1075 (docstring caveat).
TRANSIENT_CHAOS_PARAMS: dict[str, float] = {"m_w": 2.0, "m_c": 2.0, "l": 0.12739, "mu_s": 0.8, "mu_d": 0.3837}

__all__ = ["poincare_study", "long_time_behaviour", "PoincareResult", "classify", "trajectory",
           "unstable_cycle_section", "escape_rate_mle",
           "escape_rate_lsq", "survival", "FIG3_PARAMS", "TRANSIENT_CHAOS_PARAMS"]
