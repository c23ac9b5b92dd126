"""A newcomer's first minutes (issue 22): the README's two quick-start commands, timed from scratch.

    python benchmarks/bench_first_minutes.py [--keep] [--skip-tests]

Copies the checkout (``git ls-files``: what a clone holds, nothing generated) into a fresh temporary
folder and runs there, each in a new virtual environment, exactly the two commands of the README's
quick start (read from README.md, not restated here):

1. ``python3 -m venv .venv && .venv/bin/pip install . && .venv/bin/shimmy-fmu demo``
2. ``python3 -m venv .venv && .venv/bin/pip install --no-compile '.[test]' && .venv/bin/python -m pytest``

"From scratch" means a new folder, a new venv, an empty ``out/``, an empty Numba cache (it lives
in the new venv's site-packages), an empty FMU cache (``SHIMMY_FMU_CACHE`` points into the new
folder), an empty temporary folder (``TMPDIR``, also in the new folder) and the environment of a fresh
machine (:data:`FOREIGN_ENV` removed); pip's download cache is the machine's (as on any developer
machine after the first install).  It prints the wall time of each command, of the demo alone (its last line of
``out/summary.txt``), a second demo run (warm), and the targets: demo <= 30 s cold, <= 15 s warm,
command 2 <= 5 min.  The machine is shared: the load average is printed beside the figures.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: what this shell may set and a fresh machine does not: the package's own switches, another venv, and
#: Python's bytecode switches (with PYTHONDONTWRITEBYTECODE=1 no process would keep the .pyc it compiles)
FOREIGN_ENV = ("PYTHONPATH", "VIRTUAL_ENV", "SHIMMY_FMU_JIT", "PYTHONDONTWRITEBYTECODE", "PYTHONPYCACHEPREFIX")


def readme_commands() -> list[str]:
    """The two commands of the README's quick start (the first ```bash block after its heading)."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    m = re.search(r"## Quick start.*?```bash\n(.*?)```", text, re.S)
    if not m:
        raise SystemExit("README.md has no quick-start ```bash block")
    cmds = [ln.strip() for ln in m.group(1).splitlines() if ln.strip() and not ln.startswith("#")]
    if len(cmds) != 2:
        raise SystemExit(f"the README's quick start should hold exactly two commands, it holds {len(cmds)}")
    return cmds


def fresh_copy(dest: Path) -> None:
    files = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True).stdout
    for name in files.decode().split("\0"):
        if name:
            src = ROOT / name
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / name)


def timed(cmd: str, cwd: Path, env: dict, log: Path) -> tuple[float, int]:
    t0 = time.perf_counter()
    with open(log, "w") as fh:
        rc = subprocess.run(["bash", "-c", cmd], cwd=cwd, env=env, stdout=fh, stderr=subprocess.STDOUT).returncode
    return time.perf_counter() - t0, rc


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--keep", action="store_true", help="keep the temporary folders (their logs)")
    ap.add_argument("--skip-tests", action="store_true", help="time command 1 only")
    args = ap.parse_args()
    cmd1, cmd2 = readme_commands()
    print(f"machine: {os.cpu_count()} cores; load average at start {os.getloadavg()[0]:.2f}")
    results = {}
    for i, cmd in enumerate((cmd1, cmd2), 1):
        if i == 2 and args.skip_tests:
            break
        work = Path(tempfile.mkdtemp(prefix=f"shimmy_first_minutes_{i}_"))
        fresh_copy(work)
        env = {k: v for k, v in os.environ.items() if k not in FOREIGN_ENV}
        env["SHIMMY_FMU_CACHE"] = str(work / "fmu-cache")
        # a fresh machine's /tmp: pytest keeps its last three runs' folders under $TMPDIR/pytest-of-USER and
        # deletes the older ones at the end of a run (here ~12 s for 55k files of an earlier run)
        (work / "tmp").mkdir()
        env["TMPDIR"] = str(work / "tmp")
        wall, rc = timed(cmd, work, env, work / "command.log")
        results[i] = wall
        print(f"command {i}: {wall:7.1f} s wall, exit {rc}  ({cmd})")
        if rc != 0:
            print(f"  failed: see {work / 'command.log'}")
        if i == 1 and rc == 0:
            total = [ln for ln in (work / "out" / "summary.txt").read_text().splitlines() if ln.startswith("total:")]
            print(f"  demo alone, cold (its summary.txt): {total[-1] if total else '?'}")
            shutil.rmtree(work / "out")
            w2, rc2 = timed(".venv/bin/shimmy-fmu demo", work, env, work / "demo2.log")
            print(f"  demo again, warm (empty out/, caches kept): {w2:.1f} s wall, exit {rc2}")
            results["warm"] = w2
        if i == 2:
            tail = [ln for ln in (work / "command.log").read_text().splitlines() if " passed" in ln or " failed" in ln]
            print(f"  pytest: {tail[-1].strip('= ') if tail else '?'}")
        if not args.keep:
            shutil.rmtree(work, ignore_errors=True)
        else:
            print(f"  kept {work}")
    print(f"load average at end {os.getloadavg()[0]:.2f}")
    print("targets (issue 22): demo step <= 30 s cold (see its summary line above), <= 15 s warm; "
          f"command 2 <= 300 s: {results.get(2, float('nan')):.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
