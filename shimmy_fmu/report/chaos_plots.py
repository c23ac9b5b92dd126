"""Figures of the transient-chaos study (Stépán 1998, Figure 3): the 1-D Poincaré map and the
distribution of transient lifetimes with its fitted exponential tail."""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def _get(result: Any, key: str, default=None):
    if isinstance(result, dict):
        return result.get(key, default)
    if hasattr(result, key):
        return getattr(result, key)
    return getattr(result, "extra", {}).get(key, default)


def plot_poincare(result: Any, path: str) -> str:
    """Draw the 1-D map Ω_k → Ω_{k+1} on ψ = 0, ψ̇ > 0 and the lifetime histogram (log scale, fitted rate).

    Args:
        result: a :class:`shimmy_fmu.analysis.chaos.PoincareResult` or its ``to_dict()``.
        path: output image file (the format follows the extension, e.g. ``.png``).

    Returns:
        ``path``.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pairs = np.asarray(_get(result, "map_pairs", []), dtype=float).reshape(-1, 2)
    roll = np.asarray(_get(result, "map_rolling", []), dtype=bool)
    life = np.asarray(_get(result, "lifetimes", []), dtype=float)
    cens = np.asarray(_get(result, "censored", np.zeros(life.shape, bool)), dtype=bool)
    rate = _get(result, "escape_rate", math.nan)
    rate2 = _get(result, "escape_rate_lsq", math.nan)
    T0 = _get(result, "tail_start", 0.0) or 0.0
    oc = _get(result, "omega_cycle", None)
    rate = math.nan if rate is None else float(rate)
    rate2 = math.nan if rate2 is None else float(rate2)

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.6))
    if pairs.size:
        if roll.size == len(pairs) and np.any(~roll):
            ax1.plot(pairs[~roll, 0], pairs[~roll, 1], ".", ms=2, color="0.6", label="via sliding")
        sel = roll if roll.size == len(pairs) else np.ones(len(pairs), bool)
        ax1.plot(pairs[sel, 0], pairs[sel, 1], ".", ms=2, color="C0", label="rolling → rolling")
        lo, hi = float(np.nanmin(pairs)), float(np.nanmax(pairs))
        ax1.plot([lo, hi], [lo, hi], "k-", lw=0.7, label=r"$\Omega_{k+1} = \Omega_k$")
        if oc is not None and np.isfinite(oc):
            ax1.axvline(oc, color="C3", lw=0.8, ls="--", label=rf"unstable cycle $\Omega_c$ = {oc:.3g}")
    ax1.set_xlabel(r"$\Omega_k = \dot\psi$ at $\psi = 0$ (rad/s)")
    ax1.set_ylabel(r"$\Omega_{k+1}$ (rad/s)")
    ax1.set_title("1-D Poincaré map (section ψ = 0, ψ̇ > 0)")
    if ax1.get_legend_handles_labels()[0]:
        ax1.legend(fontsize=8, loc="best")

    done = life[~cens]
    if done.size:
        bins = np.linspace(0.0, max(float(np.max(life)), 1e-9), 25)
        counts, edges = np.histogram(done, bins=bins)
        centres = 0.5 * (edges[1:] + edges[:-1])
        ax2.bar(centres, np.where(counts > 0, counts, np.nan), width=np.diff(edges), color="C0", alpha=0.7,
                label=f"lifetimes ({done.size} ended, {int(np.sum(cens))} censored)")
        if np.isfinite(rate):
            n_above = float(np.sum(life > T0))
            tt = np.linspace(T0, edges[-1], 100)
            ax2.plot(tt, n_above * rate * np.diff(edges)[0] * np.exp(-rate * (tt - T0)), "C3-",
                     label=f"κ = {rate:.3g}/s (ML), {rate2:.3g}/s (LSQ)")
        ax2.set_yscale("log")
    if cens.size and np.any(cens):
        ax2.text(0.5, 0.5 if not done.size else 0.95, f"{int(np.sum(cens))} of {cens.size} runs still outside the "
                 f"cycle at t_max (censored)", transform=ax2.transAxes, ha="center", va="top", fontsize=9)
    ax2.axvline(T0, color="0.5", lw=0.7, ls=":")
    ax2.set_xlabel("transient lifetime T (s)")
    ax2.set_ylabel("count")
    ax2.set_title("lifetimes of the chaotic transient")
    if ax2.get_legend_handles_labels()[0]:
        ax2.legend(fontsize=8, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


__all__ = ["plot_poincare"]
