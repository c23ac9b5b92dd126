"""Plot of a Hopf branch (:class:`shimmy_fmu.analysis.branch.HopfBranch`): the curve coloured by
criticality, its special points, and ω and l1 along it."""

from __future__ import annotations

from pathlib import Path


def plot_hopf_branch(branch, path: str | Path) -> Path:
    """Write a PNG: left the branch in (p1, p2) with sub/supercritical colours and special points,
    right ω and l1 against p2."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    p1, p2 = branch.names
    x, y = branch.column(p1), branch.column(p2)
    w, l1 = branch.column("omega"), branch.column("l1")
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.2))
    sub = np.array([p["criticality"] == "subcritical" for p in branch.points])
    ax.plot(x, y, "-", color="0.7", lw=1)
    ax.plot(x[sub], y[sub], ".", color="tab:red", ms=3, label="subcritical")
    ax.plot(x[~sub], y[~sub], ".", color="tab:blue", ms=3, label="supercritical")
    for s in branch.special_points:
        if isinstance(s.get(p2), float):
            ax.plot(s[p1], s[p2], "k*", ms=9)
            ax.annotate(s["kind"], (s[p1], s[p2]), fontsize=8, xytext=(4, 4), textcoords="offset points")
        elif s["kind"] == "asymptote":
            ax.axvline(s[p1], color="k", ls=":", lw=1, label=f"asymptote {p1} = {s[p1]:.6g}")
    ax.set_xlabel(p1)
    ax.set_ylabel(p2)
    ax.legend(fontsize=8)
    ax.set_title(f"{branch.model}: Hopf branch")
    bx.plot(y, l1, "k-", label="l1")
    bx.axhline(0, color="0.6", lw=0.8)
    bx.set_xlabel(p2)
    bx.set_ylabel("l1")
    cx = bx.twinx()
    cx.plot(y, w, "g--", label="omega")
    cx.set_ylabel(f"omega [{branch.time_unit.split(' ')[0]}]")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
