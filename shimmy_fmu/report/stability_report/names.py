"""How the report writes names for readers: Greek letters for the declaration's ASCII names, units with
middle dots and superscripts, and the least-stable root of a spectrum (shared by every section)."""

from __future__ import annotations

import numpy as np


def least_stable(eigs) -> complex:
    """The rightmost root with Im λ >= 0 (one of each conjugate pair)."""
    ev = np.asarray(eigs, dtype=complex)
    ev = ev[ev.imag >= -1e-12 * np.maximum(1.0, np.abs(ev))]
    return complex(ev[np.argmax(ev.real)])


_GREEK = {"psi": "ψ", "Omega": "Ω", "kappa": "κ", "sigma": "σ", "d_psi": "d_ψ", "mu_s": "μ_s", "mu_d": "μ_d",
          "lambda": "λ", "omega": "ω", "q0": "q₀", "q0_sl": "q₀ₛₗ", "phi_dot": "φ̇", "p_dot": "ṗ", "I_A": "I_A"}


def greek(name: str) -> str:
    """A parameter or state name as the reader writes it (psi -> ψ, d_psi -> d_ψ)."""
    return _GREEK.get(name, name)


def pretty_unit(u: str) -> str:
    """A declared unit as printed: N.m.s/rad -> N·m·s/rad, kg.m2 -> kg·m², m/s2 -> m/s²."""
    import re
    return re.sub(r"(?<=[A-Za-z])([23])\b", lambda m: "²" if m.group(1) == "2" else "³", u.replace(".", "·"))


_WORDS = {"alpha": "α", "kappa": "κ", "sigma": "σ", "psi": "ψ", "omega": "ω", "lambda": "λ", "theta": "θ",
          "tau": "τ", "Omega": "Ω", "mu": "μ", "pi": "π", "Lambda": "Λ", "q0": "q₀"}


def greek_text(text: str) -> str:
    """Prose from a declaration with its Greek names as letters (``1/(alpha T)`` -> ``1/(α T)``)."""
    import re
    return re.sub(r"\b(" + "|".join(_WORDS) + r")\b", lambda m: _WORDS[m.group(1)], text)
