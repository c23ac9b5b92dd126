"""Bifurcation diagrams of periodic-orbit branches (amplitude against the continuation parameter).

Stable orbits are drawn solid, unstable ones dashed; folds of cycles are marked with circles,
period doublings with squares, Hopf points with a star, and the limits of ``aux_limits`` (e.g.
where rolling needs more friction than μ_s N) with a cross.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np


def _runs(stable: np.ndarray) -> list[tuple[int, int, bool]]:
    """Maximal index runs [i, j] of equal stability (consecutive runs share their end points)."""
    out, i = [], 0
    for j in range(1, len(stable) + 1):
        if j == len(stable) or stable[j] != stable[i]:
            out.append((i, min(j, len(stable) - 1), bool(stable[i])))
            i = j
    return out


def plot_orbit_branch(branch: Any, path: str | Path, *, title: str | None = None, ax=None) -> Path:
    """Draw the bifurcation diagram of an :class:`~shimmy_fmu.analysis.orbits.OrbitBranch`.

    Args:
        branch: the branch (or a list of branches, drawn on one axes).
        path: where to write the figure (PNG, PDF or SVG by extension).
        title: figure title (default: model and fixed parameters that differ from nothing).
        ax: an existing matplotlib axes to draw into (then ``path`` may be None).

    Returns:
        The path written.

    Raises:
        ParameterError: the branch holds no orbit.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from shimmy_fmu.errors import ParameterError

    branches = branch if isinstance(branch, (list, tuple)) else [branch]
    own = ax is None
    if own:
        fig, ax = plt.subplots(figsize=(6.4, 4.4))
    for k, br in enumerate(branches):
        if not br.orbits:
            raise ParameterError(f"branch of model {br.model} along '{br.parameter}' holds no orbit; nothing to plot")
        color = f"C{k}"
        mu = np.asarray(br.values, float)
        amp = np.array([o.amplitude for o in br.orbits])
        st = np.array([o.stable for o in br.orbits])
        if br.hopf is not None:
            mu = np.insert(mu, 0, br.hopf["value"])
            amp = np.insert(amp, 0, 0.0)
            st = np.insert(st, 0, st[0])
        labelled = set()
        for i, j, s in _runs(st):
            lab = ("stable" if s else "unstable") + (f" ({br.parameters_label})" if hasattr(br, "parameters_label")
                                                      else "")
            ax.plot(mu[i:j + 1], amp[i:j + 1], "-" if s else "--", color=color, lw=1.8,
                    label=None if (s, k) in labelled else lab)
            labelled.add((s, k))
        if br.hopf is not None:
            ax.plot([br.hopf["value"]], [0.0], "*", color=color, ms=11, label="Hopf")
        for f in br.folds:
            if "amplitude" in f:
                ax.plot([f["value"]], [f["amplitude"]], "o", mfc="none", color=color, ms=9, label="fold of cycles")
        for p in br.period_doublings:
            if "amplitude" in p:
                ax.plot([p["value"]], [p["amplitude"]], "s", mfc="none", color=color, ms=8, label="period doubling")
        for lim in getattr(br, "aux_limits", []) or []:
            if lim.get("reached") and "amplitude" in lim:
                ax.plot([lim["value"]], [lim["amplitude"]], "x", color="k", ms=9,
                        label=f"{lim['aux']} = {lim['limit']:g}")
    br0 = branches[0]
    amp_of = br0.orbits[0].amplitude_of
    ax.set_xlabel(br0.parameter)
    ax.set_ylabel(f"amplitude of {amp_of} (max |{amp_of}|)")
    ax.set_title(title or f"{br0.model}: periodic orbits along {br0.parameter}")
    ax.grid(True, alpha=0.3)
    handles, labels = ax.get_legend_handles_labels()
    uniq = dict(zip(labels, handles))
    ax.legend(uniq.values(), uniq.keys(), fontsize=8)
    out = None
    if path is not None:
        out = Path(path)
        out.parent.mkdir(parents=True, exist_ok=True)
        ax.figure.savefig(out, dpi=120, bbox_inches="tight")
    if own:
        plt.close(fig)
    return out
