"""The README's command lines run as printed (issue 17 item 8).

Every line of a fenced code block of README.md that starts with ``shimmy-fmu`` (or ``$ shimmy-fmu``)
is extracted.  Synopsis lines (placeholders such as ``MODEL``, ``SCENARIO.toml``, ``[...]``,
``A|B``) must name a subcommand the CLI has; every concrete line must pass the CLI's argument
parsing; and the co-simulation lines (cosim and verdict on the example scenarios) are run, with
the paths made absolute and ``--out`` in a temporary folder: a verdict must give an onset inside
its range (exit 0 or 1), a cosim must finish (exit 0).
"""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"


def readme_commands() -> list[str]:
    """The ``shimmy-fmu`` lines of README.md's code blocks, without prompts and trailing comments."""
    out, inside = [], False
    for line in README.read_text(encoding="utf-8").splitlines():
        if line.startswith("```"):
            inside = not inside
            continue
        if not inside:
            continue
        s = line.strip()
        if s.startswith("$ "):
            s = s[2:]
        if s.startswith("shimmy-fmu "):
            out.append(re.sub(r"\s+#.*$", "", s))
    return out


def _is_synopsis(cmd: str) -> bool:
    """A synopsis line: optional parts in brackets, alternatives, '...', or placeholders of two or
    more capitals (MODEL, LO:HI, SCENARIO.toml)."""
    rest = cmd.split(" ", 2)[-1]
    return bool(re.search(r"\[|\||\.\.\.", rest) or re.search(r"\b[A-Z]{2,}[A-Z0-9_]*\b", rest))


COMMANDS = readme_commands()


def test_readme_has_commands():
    assert len(COMMANDS) >= 15 and any(c.startswith("shimmy-fmu verdict examples/") for c in COMMANDS)


@pytest.mark.parametrize("cmd", COMMANDS)
def test_readme_command_parses(cmd):
    """Synopsis lines name a real subcommand; concrete lines pass the argument parser."""
    from shimmy_fmu.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    words = shlex.split(cmd)
    assert words[1] in sub.choices, cmd
    if _is_synopsis(cmd):
        return
    try:
        args = parser.parse_args(words[1:])
    except SystemExit as exc:   # argparse's error: exit status 2
        pytest.fail(f"README command does not parse: {cmd} (exit {exc.code})")
    assert args.command == words[1]


RUN = [c for c in COMMANDS if not _is_synopsis(c) and c.split()[1] in ("cosim", "verdict") and "examples/" in c]


def test_readme_runs_the_cosimulation_commands():
    assert len(RUN) >= 5, RUN


@pytest.mark.parametrize("cmd", RUN)
def test_readme_cosimulation_command_runs(cmd, tmp_path):
    """The co-simulation commands as printed (example paths made absolute, --out into tmp_path):
    a verdict gives an onset in its range (exit 0 ok or 1 warning), a cosim finishes (exit 0)."""
    words = shlex.split(cmd)[1:]
    words = [str(ROOT / w) if w.startswith("examples/") else w for w in words]
    if "--out" in words:
        k = words.index("--out") + 1
        words[k] = str(tmp_path / words[k])
    r = subprocess.run([sys.executable, "-m", "shimmy_fmu.cli"] + words + (["--json"] if words[0] == "verdict" else []),
                       capture_output=True, text=True, timeout=600, cwd=tmp_path)
    if words[0] == "cosim":
        assert r.returncode == 0, (cmd, r.stdout, r.stderr)
        return
    import json
    assert r.returncode in (0, 1), (cmd, r.returncode, r.stdout[-2000:], r.stderr[-2000:])
    d = json.loads(r.stdout)
    lo, hi = d["range"]
    assert d["onset"] is not None and lo < d["onset"] < hi, d.get("reason")
