"""The symbolic stability report derives Eq. (3) from the declaration in closed form.

Expected formulas are the hand derivations in the rigid-wheel docstring (Routh–Hurwitz on
J λ³ + c2 λ² + (s l² + d_p l v) λ + s l v): l_cr = R sqrt(3 m_w/(2 m_c)) without damping, and with
torsional damping only, m_c l² v/6 + d_psi l − m_w R² v/4 = 0.  Comparison is exact (SymPy
simplification of the difference to 0), not numerical."""

import sympy as sp

from shimmy_fmu.analysis.symbolic import symbolic_stability_report
from shimmy_fmu.cli import main
from shimmy_fmu.equations import get_model

R, m_w, m_c, v, s, l, d_psi = sp.symbols("R m_w m_c v s l d_psi", positive=True)


def test_undamped_l_cr_closed_form_free_of_v_and_s():
    r = symbolic_stability_report(get_model("rigid-wheel"), {"d_p": 0, "d_psi": 0}, solve_for="l")
    assert len(r.boundary) == 1
    b = r.boundary[0]
    assert sp.simplify(b - R * sp.sqrt(sp.Rational(3, 2) * m_w / m_c)) == 0
    assert {str(x) for x in b.free_symbols} == {"R", "m_w", "m_c"}      # neither v nor s (Eq. 3)


def test_damped_boundary_closed_form():
    r = symbolic_stability_report(get_model("rigid-wheel"), {"d_p": 0}, solve_for="l")
    assert len(r.boundary) == 1
    b = r.boundary[0]
    assert sp.simplify(m_c * b**2 * v / 6 + d_psi * b - m_w * R**2 * v / 4) == 0


def test_characteristic_polynomial_matches_hand_derivation():
    """a_2 = c2/J, a_1 = s l²/J, a_0 = s l v/J with J = m_c l²/3 + m_w R²/4, c2 = m_c l v/2 (no damping)."""
    r = symbolic_stability_report(get_model("rigid-wheel"), {"d_p": 0, "d_psi": 0})
    J = m_c * l**2 / 3 + m_w * R**2 / 4
    expected = [1, m_c * l * v / 2 / J, s * l**2 / J, s * l * v / J]
    assert all(sp.simplify(a - e) == 0 for a, e in zip(r.charpoly, expected))


def test_report_cli_prints_markdown_with_the_solved_boundary(capsys):
    """Without --out the report prints its Markdown; the closed-form section gives Eq. (3) (the same closed
    form as above, as LaTeX) and --solve l with the dampers at 0 (numbers substituted first, issue 21) its
    value at the defaults, R√(3m_w/(2m_c)) = 0.1·√(9/4) = 0.15 m, to ten digits."""
    assert main(["report", "rigid-wheel", "-p", "d_p=0", "-p", "d_psi=0", "--solve", "l"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("# Stability report: rigid-wheel") and "Routh" in out
    assert r"l_{cr} = \frac{\sqrt{6} R \sqrt{m_{w}}}{2 \sqrt{m_{c}}}" in out
    assert "| 0.15 | Hopf (a pair ±iω) |" in out
