"""The string tyre's linear sections: the closed-form characteristic function D(λ) of
:mod:`shimmy_fmu.equations.string_tyre` (transcendental: the contact-line memory is a distributed delay,
so there is no ODE Jacobian), checked against the declaration's two independent implementations, and
the boundaries it has in closed form."""

from __future__ import annotations

import numpy as np

from .context import Context, guarded
from .document import Section
from .document import lazy_sympy


def _symbols(sp):
    return {n: sp.Symbol(n, positive=True) for n in ("a", "sigma", "l", "c", "I_A", "v")} | {
        "k": sp.Symbol("k", nonnegative=True), "lam": sp.Symbol("lambda")}


def string_characteristic(sp):
    """(D(λ), its parts, symbols) of formula (D) of the declaration's docstring, in SymPy."""
    S = _symbols(sp)
    a, s, l, c, I_A, v, k, lam = (S[n] for n in ("a", "sigma", "l", "c", "I_A", "v", "k", "lam"))
    mu = lam / v
    E = sp.exp(-2 * a * lam / v)
    G = (l - a) * (1 - E) / mu + (1 - E) / mu ** 2 - 2 * a * E / mu
    Y = v * (s - l + a) / (s * lam + v)
    K0 = 2 * a * (l ** 2 + a ** 2 / 3) + s * (l - a - s) * (l - a) + s * (l + a + s) * (l + a)
    D = I_A * lam ** 2 + k * lam + c * (K0 + Y * (G + s * (l - a - s) + s * (l + a + s) * E))
    return D, {"G": G, "Y": Y, "K0": K0, "E": E}, S


def _dtilde(dde: dict, Lam: complex) -> complex:
    """D̃(Λ) of the declaration's linear DDE (m3 Λ³ + m2 Λ² + m1 Λ + m0 − ∫₋₁⁰ (k0 + k1 θ) e^(Λθ) dθ − b e^(−Λ)),
    the distributed kernel integrated in closed form."""
    k0, k1 = dde["kernel"]
    (b, _), = dde["delays"]
    e = np.exp(-Lam)
    i0 = (1 - e) / Lam
    i1 = -1 / Lam ** 2 + e / Lam + e / Lam ** 2
    return (dde["m3"] * Lam ** 3 + dde["m2"] * Lam ** 2 + dde["m1"] * Lam + dde["m0"] - k0 * i0 - k1 * i1 - b * e)


def string_sections(ctx: Context) -> None:
    """Linearisation (D(λ) in closed form, checked) and the closed-form boundaries of the string tyre."""
    sp = lazy_sympy()
    m = ctx.model
    vals = ctx.values

    def lin(sec: Section) -> None:
        D, parts, S = string_characteristic(sp)
        sec.p("The contact-line memory makes the torque a functional of the history, so the linearisation is not an "
              "ODE Jacobian but a characteristic function.  Linearising the exact contact geometry (14′)–(15′) of the "
              "declaration (ψ ↦ εψ, first order in ε): the contact point at x was laid τ = (a − x)/v ago, and")
        y = sp.Function("y")
        t, x = sp.symbols("t x")
        sec.eq(sp.Function("q")(x, t), (S["l"] - x) * sp.Function("psi")(t) + y(t - (S["a"] - x) / S["v"]),
               ref="(14′)–(15′) linearised")
        sec.p("where y = q₁ − (l − a)ψ is the lateral ground position of the leading contact point; the leading-edge "
              "equation (9′) linearised is ẏ = −(v/σ) y + (v/σ)(σ − l + a) ψ.  With ψ = e^(λt) the torque "
              "M = −c∫(l − x) q dx over the whole string (contact and both exponential free parts) gives, with "
              "E = e^(−2aλ/v):")
        for name in ("Y", "G", "K0"):
            sec.eq(sp.Symbol(name), parts[name], ref="string-tyre docstring, formula (D)")
        sec.eq(sp.Function("D")(S["lam"]), D, ref="formula (D)")
        ctx.add_form("D", D, "characteristic function of the linearised string-tyre [N m], lambda in 1/s; "
                     "straight running is stable iff all roots have Re < 0", "equations/string_tyre.py, formula (D)")
        f = sp.lambdify([S[n] for n in ("a", "sigma", "l", "c", "I_A", "v", "k", "lam")], D, "numpy")
        char = m.extras["characteristic"]
        dde = m.extras["linear_dde"](vals)
        T = dde["time_scale"]
        alpha = dde["alpha"]
        args = [vals[n] for n in ("a", "sigma", "l", "c", "I_A", "v")] + [vals.get("k", 0.0)]
        lams = [alpha * z for z in (0.3 + 1j, -0.2 + 0.5j, 1.5j, 0.1 + 2j, -0.5 + 0.1j)]
        worst_a = worst_b = 0.0
        for lam in lams:
            d_sym = complex(f(*args, lam))
            d_dir = complex(char(vals, lam))
            d_dde = _dtilde(dde, lam * T) * vals["v"] * vals["I_A"] / T ** 2 / (vals["sigma"] * lam + vals["v"])
            worst_a = max(worst_a, abs(d_sym - d_dir) / abs(d_dir))
            worst_b = max(worst_b, abs(d_sym - d_dde) / abs(d_dir))
        ctx.numeric["characteristic_check"] = max(worst_a, worst_b)
        sec.p(f"Check at the report's parameters on 5 test values of λ (multiples of α = {alpha:.4g} rad/s): the "
              f"expression above against the declaration's direct D(λ) (extras['characteristic']): max relative "
              f"difference {worst_a:.1e}; against its scaled third-order DDE (extras['linear_dde'], time unit "
              f"T = 2a/v = {T:.4g} s, (σλ + v)D/(v I_A/T²) = D̃(λT)): {worst_b:.1e}.")
        sec.p("D is meromorphic with one pole at λ = −v/σ; (σλ + v)D is a retarded quasi-polynomial of third order, "
              "whose roots (all of D's) are certified by the argument principle in the summary, the chart and the "
              "boundaries below.")

    def bounds(sec: Section) -> None:
        D, parts, S = string_characteristic(sp)
        a, s, l, c, I_A = (S[n] for n in ("a", "sigma", "l", "c", "I_A"))
        K0 = parts["K0"]
        sec.p("At l = a + σ the factor σ − l + a of the memory term vanishes at every speed: the memory drops out, "
              "D = I_A λ² + kλ + c K0, and for k = 0 the roots ±iω with")
        w = sp.sqrt(c * K0.subs(l, a + s) / I_A)
        sec.eq(sp.Symbol("l_b"), a + s, ref="docstring, limit v → ∞ (creep tyre's Eq. 10)", label="boundary at every v")
        sec.eq(sp.Symbol("omega_b"), sp.simplify(w), ref="D at l = a + σ")
        ctx.add_form("l_boundary", a + s, "caster length on which the string tyre (k = 0) is on a stability boundary "
                     "at every speed; at high speed the only boundary (creep tyre's Eq. 10)",
                     "equations/string_tyre.py (limit v -> inf)")
        ctx.add_form("omega_boundary", sp.simplify(w), "frequency [rad/s] on l = a + sigma (k = 0)", "D at l = a + sigma")
        sec.p("Limits (each a test of tests/test_string_tyre.py): σ → 0 gives the delay tyre's characteristic function "
              "(same roots after the paper's scaling); a → 0 gives the cubic σI_Aλ³ + vI_Aλ² + 2cσ²l²λ + 2cσ²lv, "
              "Hurwitz iff l > σ (l_cr = σ); v → ∞ gives l_cr → a + σ.  At low speed the memory adds the lobes "
              "of the chart (their spacing in v shrinks like the delay 2a/v).")
        ctx.add_form("l_cr_no_contact", s + 0 * a, "critical caster length as a -> 0 (point contact with relaxation)",
                     "equations/string_tyre.py (limit a -> 0)")

    guarded(ctx, "linearisation", "Linearisation and characteristic function",
            "Takács, Orosz, Stépán 2009; formula (D)", lin)
    guarded(ctx, "closed-forms", "Stability conditions in closed form", "", bounds)


def string_window_note(ctx: Context, sec: Section) -> None:
    sec.note("Which model each result is for: the characteristic function, the chart and the boundaries are linear "
             "results of the exact contact-line memory (its linearisation is the fixed window τ = (a − x)/v); the "
             "Hopf coefficients l1 are those of the nonlinear model (exact geometry (14′)–(15′), "
             "shimmy_fmu.analysis.dde.string_hopf); the simulations integrate the exact memory "
             "(shimmy_fmu.analysis.dde.string_simulate).", "info")
