"""What every ``shimmy-fmu`` command shares: the argument parser class, the NAME=VALUE, LO:HI and
axis parsers, the model lookup, and the output helpers (text or ``--json``, output paths).

The command modules of this package import this one and never each other.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import re
from pathlib import Path
from typing import Sequence

from shimmy_fmu.errors import ParameterError


class Parser(argparse.ArgumentParser):
    """argparse with the CLI's error rule: one line on stderr, exit status 2.  A value that starts
    with a negative number (``--range -10:10``, ``--near -0.5``, ``-1e-3``) is a value, not an option
    (argparse's own rule knows only plain negative numbers like ``-10``)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?([:,].*)?$")

    def error(self, message: str):  # one line, exit 2 (argparse prints usage too)
        self.exit(2, f"shimmy-fmu: error: {message} (see '{self.prog} --help')\n")


def number(text: str, what: str) -> float:
    """``text`` as a finite float; ParameterError naming ``what`` otherwise."""
    try:
        val = float(text)
    except ValueError:
        raise ParameterError(f"{what} '{text}' is not a number") from None
    if not math.isfinite(val):
        raise ParameterError(f"{what} '{text}' is not a finite number")
    return val


def assignments(items: Sequence[str] | None, what: str) -> dict[str, float]:
    """``["a=1", "b=2"]`` -> ``{"a": 1.0, "b": 2.0}``; a malformed or repeated item is a ParameterError."""
    out: dict[str, float] = {}
    for item in items or []:
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise ParameterError(f"{what} '{item}' is not NAME=VALUE")
        if name in out:
            raise ParameterError(f"{what} '{name}' is given twice")
        out[name] = number(value, f"value of {what} '{name}'")
    return out


def value_range(text: str, what: str) -> tuple[float, float]:
    """``"LO:HI"`` -> (lo, hi) with lo < hi, both finite."""
    parts = text.split(":")
    if len(parts) != 2:
        raise ParameterError(f"{what} '{text}' is not LO:HI")
    lo, hi = (number(p, what) for p in parts)
    if not lo < hi:
        raise ParameterError(f"{what} '{text}' is empty: need LO < HI")
    return lo, hi


def axis(text: str, what: str, with_n: bool = True) -> tuple:
    """``"NAME=LO:HI:N"`` -> (name, lo, hi, n) (or ``"NAME=LO:HI"`` -> (name, lo, hi) with ``with_n=False``)."""
    name, sep, rng = text.partition("=")
    parts = rng.split(":")
    if not sep or not name or len(parts) != (3 if with_n else 2):
        raise ParameterError(f"{what} '{text}' is not NAME=LO:HI{':N' if with_n else ''}")
    lo, hi = (number(p, what) for p in parts[:2])
    if not lo < hi:
        raise ParameterError(f"{what} '{text}' is empty: need LO < HI")
    if not with_n:
        return name, lo, hi
    try:
        n = int(parts[2])
    except ValueError:
        raise ParameterError(f"{what} '{text}': N = '{parts[2]}' is not an integer") from None
    if not 2 <= n <= 2000:
        raise ParameterError(f"{what} '{text}': N = {n} is outside [2, 2000]")
    return name, lo, hi, n


def model(name: str):
    """The registered declaration ``name`` (ParameterError naming the known models otherwise)."""
    from shimmy_fmu.equations import get_model
    return get_model(name)


def emit(args, data: dict, text: str) -> None:
    """Print ``data`` as JSON with ``--json``, else ``text``."""
    if getattr(args, "json", False):
        from shimmy_fmu.analysis.results import jsonable
        print(json.dumps(jsonable(data), indent=2))
    else:
        print(text)


def fmt_params(d: dict) -> str:
    return ", ".join(f"{k}={v:.6g}" for k, v in d.items() if isinstance(v, (int, float)))


def units(m) -> dict[str, str]:
    """Unit of every parameter and alias of declaration ``m`` (for axis labels)."""
    u = {n: p.unit for n, p in m.parameters.items()}
    u.update({n: a.unit for n, a in m.aliases.items()})
    return u


def out_path(text: str, allowed: tuple[str, ...]) -> Path:
    """Validate an output file name (its folder is made only when something is written)."""
    path = Path(text)
    if path.suffix.lower() not in allowed:
        raise ParameterError(f"--out '{text}' must end in {' or '.join(allowed)}")
    return path


def write(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)


def count(minimum: int):
    """argparse type: an integer >= minimum."""
    def parse(text: str) -> int:
        try:
            n = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"'{text}' is not an integer") from None
        if n < minimum:
            raise argparse.ArgumentTypeError(f"{n} is below the smallest allowed value {minimum}")
        return n
    return parse


def add_common(p, model: bool = True, js: bool = True, params: bool = True) -> None:
    """The arguments most commands take: MODEL, ``-p NAME=VALUE`` (repeatable) and ``--json``."""
    if model:
        p.add_argument("model", help="model name (see 'shimmy-fmu models')")
    if params:
        p.add_argument("-p", action="append", metavar="NAME=VALUE", help="parameter value (repeatable)")
    if js:
        p.add_argument("--json", action="store_true", help="machine-readable output")


def bad_input(args, lines: list[str], problems: list[dict] | None = None) -> int:
    """Bad input: one line per problem on stderr, or one JSON object with ``--json``; returns the exit
    status 2 (the caller returns it)."""
    if getattr(args, "json", False):
        print(json.dumps({"status": "bad-input", "errors": [ln.removeprefix("shimmy-fmu: ") for ln in lines],
                          "problems": problems or []}), file=sys.stderr)
    else:
        for ln in lines:
            print(ln, file=sys.stderr)
    return 2
