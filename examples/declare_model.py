"""Declare a model once and analyse it: the Brusselator, x' = A − (B+1)x + x²y, y' = Bx − x²y.

Shows the declaration API (parameters with units, bounds and descriptions; states; one mode) and
the generic analyses that read it: linear stability, the Hopf boundary in B, and the first
Lyapunov coefficient (known answer: Hopf at B = 1 + A², l1 = −(A²+2)/(2A(2A²+1))).

Run: python examples/declare_model.py
"""

from __future__ import annotations


def build_brusselator(A: float = 1.0):
    from shimmy_fmu.equations import ModelBuilder

    b = ModelBuilder("brusselator", "Brusselator reaction (a textbook Hopf bifurcation)")
    B = b.parameter("B", unit="1", default=1.5, min=0, description="feed parameter (bifurcation parameter)")
    x = b.state("x", unit="1", description="concentration x", start=A)
    y = b.state("y", unit="1", description="concentration y", start=1.5 / A)
    b.mode("default", {x: A - (B + 1) * x + x**2 * y, y: B * x - x**2 * y})
    return b.build()


def main(quick: bool = False) -> dict:
    from shimmy_fmu.analysis import hopf_normal_form, linear_stability, stability_boundaries

    A = 1.0
    model = build_brusselator(A)
    st = linear_stability(model, {"B": 1.5})
    bnd = stability_boundaries(model, "B", 0.5, 4.0, options={"n_grid": 21 if quick else 201})
    hopf = hopf_normal_form(model, "B", 2.0)
    print(f"B = 1.5: {'stable' if st.stable else 'unstable'}, eigenvalues {st.eigenvalues}")
    for c in bnd.crossings:
        print(f"crossing at B = {c.value:.12g} ({c.kind}, {c.direction}), omega = {c.omega:.6g}")
    print(f"l1 = {hopf.l1:.10g} (known answer {-(A**2 + 2) / (2 * A * (2 * A**2 + 1)):.10g}), {hopf.criticality}")
    return {"stable": st.stable, "crossings": [c.value for c in bnd.crossings], "l1": hopf.l1}


if __name__ == "__main__":
    main()
