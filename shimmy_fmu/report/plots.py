"""Figures of analysis results (matplotlib, headless).  Model modules never plot."""

from __future__ import annotations

from typing import Mapping

import numpy as np

from shimmy_fmu.analysis.results import StabilityChart


def _mpl():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _label(name: str, units: Mapping[str, str] | None) -> str:
    u = (units or {}).get(name)
    return f"{name} [{u}]" if u and u != "1" else name


def plot_chart(chart: StabilityChart, path, *, units: Mapping[str, str] | None = None, title: str | None = None,
               frequency_key: str = "omega_over_alpha") -> None:
    """Draw a stability chart: regions shaded by the number of unstable roots (white = stable),
    region borders, boundary curves from ``chart.curves`` (solid; dashed where a curve's
    ``criticality`` entry is "subcritical"), and, if the curves carry ``frequency_key`` values, an
    upper panel of the frequency along the boundaries (as in the paper's Fig. 5)."""
    plt = _mpl()
    from matplotlib.colors import BoundaryNorm, ListedColormap

    counts = np.asarray(chart.unstable_count)
    has_freq = any(frequency_key in c for c in chart.curves)
    if has_freq:
        fig, (axf, ax) = plt.subplots(2, 1, figsize=(7.5, 7.5), sharex=True, gridspec_kw={"height_ratios": [1, 2.4]})
    else:
        fig, ax = plt.subplots(figsize=(7.5, 5.5))
    kmax = max(int(counts.max()), 1)
    colours = ["#ffffff"] + [plt.cm.Reds(0.25 + 0.6 * k / max(kmax, 1)) for k in range(1, kmax + 1)]
    cmap = ListedColormap(colours)
    norm = BoundaryNorm(np.arange(-0.5, kmax + 1.5), cmap.N)
    mesh = ax.pcolormesh(chart.x_values, chart.y_values, counts, cmap=cmap, norm=norm, shading="nearest")
    present = np.unique(counts)
    if len(present) > 1:  # one border line between each pair of neighbouring counts present
        ax.contour(chart.x_values, chart.y_values, counts, levels=(present[:-1] + present[1:]) / 2, colors="k",
                   linewidths=0.7)
    for c in chart.curves:
        x, y = np.asarray(c["x"], float), np.asarray(c["y"], float)
        crit = c.get("criticality")
        if crit is not None:
            crit = np.asarray(crit)
            for style, key in (("-", "supercritical"), ("--", "subcritical")):
                yy = np.where(crit == key, y, np.nan)
                ax.plot(x, yy, style, color="navy", lw=1.4)
        else:
            ax.plot(x, y, "-", color="navy", lw=1.2)
        if has_freq and frequency_key in c:
            axf.plot(x, np.asarray(c[frequency_key], float), "-", color="navy", lw=1.0)
    ax.set_xlim(chart.x_values[0], chart.x_values[-1])
    ax.set_ylim(chart.y_values[0], chart.y_values[-1])
    ax.set_xlabel(_label(chart.x_name, units))
    ax.set_ylabel(_label(chart.y_name, units))
    cb = fig.colorbar(mesh, ax=ax, ticks=range(kmax + 1), fraction=0.04)
    cb.set_label("number of unstable roots (white: stable)")
    if any(c.get("criticality") is not None for c in chart.curves):
        ax.plot([], [], "-", color="navy", label="supercritical Hopf")
        ax.plot([], [], "--", color="navy", label="subcritical Hopf")
        ax.legend(loc="best", fontsize=8)
    if has_freq:
        axf.set_ylabel("omega / alpha")
        axf.grid(alpha=0.3)
    fixed = ", ".join(f"{k}={v:g}" for k, v in chart.parameters.items() if isinstance(v, (int, float)))
    (axf if has_freq else ax).set_title(title or f"{chart.model}: stability chart", fontsize=11)
    fig.text(0.01, 0.005, fixed, fontsize=6, color="0.35", wrap=True)
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    fig.savefig(path, dpi=130)
    plt.close(fig)


def plot_time_series(runs, path, *, ylabel: str, title: str | None = None) -> None:
    """Draw time series ``runs = [(label, t, y), ...]`` one above the other (shared time axis)."""
    plt = _mpl()
    fig, axes = plt.subplots(len(runs), 1, figsize=(7.5, 1.9 * len(runs) + 0.8), sharex=True, squeeze=False)
    for ax, (label, t, y) in zip(axes[:, 0], runs):
        ax.plot(t, y, "-", color="navy", lw=0.9)
        ax.set_ylabel(ylabel)
        ax.set_title(label, fontsize=9, loc="left")
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    if title:
        fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
