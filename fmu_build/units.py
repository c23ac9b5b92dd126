"""SI unit strings of the declarations -> FMI 2.0 ``<Unit>``/``<BaseUnit>`` exponents.

Declarations write units as products of symbols separated by ``.``, an optional single ``/``
for the denominator, and trailing integer exponents (``N.m.s/rad``, ``m/s2``, ``kg.m2``; ``1`` is
dimensionless).  :func:`base_unit` returns the exponents of kg, m, s and rad, or None for a
symbol it does not know (the unit is then written without a BaseUnit, which FMI allows).
"""

from __future__ import annotations

import re

_BASE = {
    "kg": {"kg": 1}, "m": {"m": 1}, "s": {"s": 1}, "rad": {"rad": 1},
    "N": {"kg": 1, "m": 1, "s": -2}, "J": {"kg": 1, "m": 2, "s": -2}, "W": {"kg": 1, "m": 2, "s": -3},
    "Hz": {"s": -1},
}
_TOKEN = re.compile(r"^([A-Za-z]+)(-?\d+)?$")


def base_unit(unit: str) -> dict[str, int] | None:
    """Exponents of the SI base units (and rad) of ``unit``; ``{}`` for ``1``; None if unknown."""
    if unit in ("1", ""):
        return {}
    num, _, den = unit.partition("/")
    out: dict[str, int] = {}
    for part, sign in ((num, 1), (den, -1)):
        if not part:
            continue
        for tok in part.split("."):
            if tok == "1":
                continue
            m = _TOKEN.match(tok)
            if not m or m.group(1) not in _BASE:
                return None
            e = int(m.group(2) or 1) * sign
            for k, v in _BASE[m.group(1)].items():
                out[k] = out.get(k, 0) + v * e
    return {k: v for k, v in out.items() if v != 0}
