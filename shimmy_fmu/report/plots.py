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


def _label(name: str, units: Mapping[str, str] | None, key: str | None = None) -> str:
    u = (units or {}).get(key or name)
    return f"{name} [{u}]" if u and u != "1" else name


def _emptiest_corner(ax, pts, n_entries: int) -> str:
    """The legend corner that covers the fewest of the drawn boundary points ``pts`` [(x, y) arrays]: a box
    of 40 % of the width and 6 % of the height per entry in each corner of the axes.  Matplotlib's "best"
    does the same over every artist, including each of the chart's 160 000 shaded cells (seconds a chart)."""
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    xs = np.concatenate([p[0] for p in pts]) if pts else np.zeros(0)
    ys = np.concatenate([p[1] for p in pts]) if pts else np.zeros(0)
    ok = np.isfinite(xs) & np.isfinite(ys)
    u, v = (xs[ok] - x0) / ((x1 - x0) or 1.0), (ys[ok] - y0) / ((y1 - y0) or 1.0)
    w, h = 0.4, min(0.9, 0.06 * n_entries + 0.04)
    boxes = {"upper right": (1 - w, 1, 1 - h, 1), "upper left": (0, w, 1 - h, 1),
             "lower left": (0, w, 0, h), "lower right": (1 - w, 1, 0, h)}
    return min(boxes, key=lambda k: int(np.sum((u >= boxes[k][0]) & (u <= boxes[k][1]) & (v >= boxes[k][2])
                                               & (v <= boxes[k][3]))))


def plot_chart(chart: StabilityChart, path, *, units: Mapping[str, str] | None = None, title: str | None = None,
               frequency_key: str = "omega_over_alpha", design: tuple[float, float] | None = None,
               marks: list[tuple[float, float, str]] | None = None, labels: Mapping[str, str] | None = None,
               reference: list[dict] | None = None, reference_label: str = "reference") -> None:
    """Draw a stability chart: regions shaded by the number of unstable roots (white = stable; the cell
    of each grid value centred on it), a discrete colour bar with the counts that occur only, boundary
    curves from ``chart.curves`` (lines; dashed where a curve's ``criticality`` entry is "subcritical";
    dots where a curve is a set of exact ``points``), the design point ``design`` = (x, y) as a star,
    further ``marks`` [(x, y, label)] (e.g. the double-Hopf point P), and, if the curves carry
    ``frequency_key`` values, an upper panel of the frequency along the boundaries (the paper's Fig. 5).
    ``labels`` maps parameter names to the axis symbols (kappa -> κ); ``reference`` curves (another
    model's boundaries, e.g. the exact DDE over its discretisation) are drawn as thin grey lines."""
    plt = _mpl()
    from matplotlib.colors import BoundaryNorm, ListedColormap

    counts = np.asarray(chart.unstable_count)
    has_freq = any(frequency_key in c for c in chart.curves)
    if has_freq:
        fig, (axf, ax) = plt.subplots(2, 1, figsize=(7.5, 7.5), sharex=True, gridspec_kw={"height_ratios": [1, 2.4]})
    else:
        fig, ax = plt.subplots(figsize=(7.5, 5.5))
    present = [int(k) for k in np.unique(counts)]
    if 0 not in present:
        present = [0] + present
    kmax = max(max(present), 1)
    colours = ["#ffffff" if k == 0 else plt.cm.Reds(0.25 + 0.6 * k / kmax) for k in present]
    cmap = ListedColormap(colours)
    # one colour per count that occurs: map each count to its index among the present ones
    index = np.searchsorted(present, counts)
    norm = BoundaryNorm(np.arange(-0.5, len(present) + 0.5), cmap.N)
    mesh = ax.pcolormesh(chart.x_values, chart.y_values, index, cmap=cmap, norm=norm, shading="nearest")
    drew_points = undecided = False
    for c in chart.curves:
        x, y = np.asarray(c["x"], float), np.asarray(c["y"], float)
        if c.get("points"):
            ax.plot(x, y, ".", color="navy", ms=2.2, label=None if drew_points else "boundary (exact points)")
            drew_points = True
            continue
        crit = c.get("criticality")
        if crit is not None:
            crit = np.asarray(crit)
            for style, key in (("-", "supercritical"), ("--", "subcritical")):
                yy = np.where(crit == key, y, np.nan)
                ax.plot(x, yy, style, color="navy", lw=1.4)
            rest = ~np.isin(crit, ["supercritical", "subcritical"])
            if np.any(rest):      # degenerate (l1 = 0, e.g. L = 1) or not computed: drawn, dotted
                ax.plot(x, np.where(rest, y, np.nan), ":", color="navy", lw=1.6,
                        label=None if undecided else "Hopf, criticality undecided")
                undecided = True
        else:
            ax.plot(x, y, "-", color="navy", lw=1.2)
        if has_freq and frequency_key in c:
            axf.plot(x, np.asarray(c[frequency_key], float), "-", color="navy", lw=1.0)
    for i, c in enumerate(reference or []):
        ax.plot(np.asarray(c["x"], float), np.asarray(c["y"], float), "-", color="0.45", lw=0.9, zorder=1,
                label=reference_label if i == 0 else None)
    ax.set_xlim(chart.x_values[0], chart.x_values[-1])
    ax.set_ylim(chart.y_values[0], chart.y_values[-1])
    lab = dict(labels or {})
    ax.set_xlabel(_label(lab.get(chart.x_name, chart.x_name), units, chart.x_name))
    ax.set_ylabel(_label(lab.get(chart.y_name, chart.y_name), units, chart.y_name))
    cb = fig.colorbar(mesh, ax=ax, ticks=range(len(present)), fraction=0.04)
    cb.ax.set_yticklabels([str(k) for k in present])
    cb.set_label("number of unstable roots (white: stable)")
    if any(c.get("criticality") is not None for c in chart.curves):
        ax.plot([], [], "-", color="navy", label="supercritical Hopf")
        ax.plot([], [], "--", color="navy", label="subcritical Hopf")
    if design is not None:
        ax.plot([design[0]], [design[1]], marker="*", ms=15, color="gold", mec="k", mew=1.0, ls="none",
                label="design point", zorder=5)
    for mx, my, mlabel in marks or []:
        ax.plot([mx], [my], marker="D", ms=7 if mlabel else 4, color="limegreen", mec="k", ls="none", zorder=5)
        if mlabel:
            ax.annotate(mlabel, (mx, my), textcoords="offset points", xytext=(6, 6), fontsize=10, weight="bold")
    handles, _ = ax.get_legend_handles_labels()
    if handles:
        pts = [(np.asarray(c["x"], float), np.asarray(c["y"], float)) for c in list(chart.curves) + list(reference or [])]
        pts += [(np.array([mx]), np.array([my])) for mx, my, _ in marks or []]
        if design is not None:
            pts.append((np.array([design[0]]), np.array([design[1]])))
        ax.legend(loc=_emptiest_corner(ax, pts, len(handles)), fontsize=8, framealpha=0.9)
    if has_freq:
        axf.set_ylabel("ω/α")
        axf.grid(alpha=0.3)
        if design is not None:
            axf.axvline(design[0], color="0.5", lw=0.8, ls=":")
    fixed = ", ".join(f"{lab.get(k, k)} = {v:g}" for k, v in chart.parameters.items() if isinstance(v, (int, float)))
    (axf if has_freq else ax).set_title(title or f"{chart.model}: stability chart", fontsize=11)
    fig.text(0.01, 0.005, "fixed: " + fixed, fontsize=6, color="0.35", wrap=True)
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    fig.savefig(path, dpi=130)
    plt.close(fig)


def plot_damping(xs, zeta, freq, path, *, xlabel: str, design: float | None = None, title: str | None = None,
                 boundaries: list[float] | None = None) -> None:
    """Damping ratio ζ = −Re λ/|λ| of the least-stable mode (upper) and its frequency [Hz] (lower)
    against the speed along the design line; ζ < 0 is unstable (shaded)."""
    plt = _mpl()
    fig, (az, af) = plt.subplots(2, 1, figsize=(7.5, 5.2), sharex=True, gridspec_kw={"height_ratios": [1.6, 1]})
    az.axhspan(min(float(np.nanmin(zeta)), 0) - 0.05, 0, color="#fdecec", zorder=0)
    az.axhline(0, color="0.4", lw=0.8)
    az.plot(xs, zeta, "-", color="navy", lw=1.4)
    af.plot(xs, freq, "-", color="navy", lw=1.2)
    for b in boundaries or []:
        for a in (az, af):
            a.axvline(b, color="#a3262a", lw=0.8, ls="--")
    if design is not None:
        for a in (az, af):
            a.axvline(design, color="goldenrod", lw=1.4)
        az.plot([design], [np.interp(design, xs, zeta)], marker="*", ms=14, color="gold", mec="k", ls="none",
                label="design point")
        az.legend(loc="best", fontsize=8)
    az.set_ylabel("damping ratio ζ")
    af.set_ylabel("frequency [Hz]")
    af.set_xlabel(xlabel)
    az.grid(alpha=0.3)
    af.grid(alpha=0.3)
    az.set_ylim(min(float(np.nanmin(zeta)), 0) - 0.05 * max(1e-3, float(np.nanmax(np.abs(zeta)))),
                max(float(np.nanmax(zeta)), 0) * 1.08 + 1e-3)
    if title:
        az.set_title(title, fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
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
