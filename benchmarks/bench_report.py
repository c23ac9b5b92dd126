"""Stability report wall time per model at the defaults, with the time per section (issue 21 item 7).

Each report is built in a fresh process, as ``shimmy-fmu report MODEL --out DIR`` runs it (imports,
SymPy derivations and the DDE backend's compiled root finder loaded from its cache included), and
the full and the ``quick`` report are measured side by side; the full report twice, with the
symbolic cache off (cold: the delay tyres derive D(λ) with SymPy, 3–4 s) and on (warm:
:mod:`shimmy_fmu.report.stability_report.symcache`).  The budget is 10 s per full report on
one core of the reference machine; the load of the machine is printed with the times because the
numbers scale with it.

Run: python benchmarks/bench_report.py [--quick] [MODEL ...]
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time

MODELS = ("rigid-wheel", "creep-tyre", "delay-tyre", "delay-tyre-eq17", "delay-tyre-mol")
BUDGET_S = 10.0

_CHILD = """
import json, sys, time
t0 = time.perf_counter()
from shimmy_fmu.report.stability_report import stability_report, write_report
rep = stability_report(sys.argv[1], out=sys.argv[2], quick=sys.argv[3] == "1")
write_report(rep, sys.argv[2])
print(json.dumps({"wall_s": time.perf_counter() - t0, "runtime_s": rep.runtime_s,
                  "sections": rep.numeric.get("section_runtime_s", {}),
                  "failed": [s.id for s in rep.sections if s.status != "ok"]}))
"""


def run(model: str, quick: bool, cache: bool = True) -> dict:
    env = dict(os.environ)
    if not cache:
        env["SHIMMY_FMU_SYMBOLIC_CACHE"] = "off"
    with tempfile.TemporaryDirectory() as d:
        t = time.perf_counter()
        r = subprocess.run([sys.executable, "-c", _CHILD, model, d, "1" if quick else "0"], capture_output=True,
                           text=True, check=True, env=env)
        out = json.loads(r.stdout.strip().splitlines()[-1])
        out["process_s"] = time.perf_counter() - t
    return out


def main(quick: bool = False, models=MODELS) -> dict:
    res = {}
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; budget {BUDGET_S:g} s per full report")
    for m in models:
        cold = run(m, False, cache=False) if not quick else None
        full = run(m, False) if not quick else None
        q = run(m, True)
        res[m] = {"full_cold": cold, "full": full, "quick": q}
        f = full or q
        top = sorted(f["sections"].items(), key=lambda kv: -kv[1])[:4]
        print(f"{m:16s} full cold {cold['process_s']:5.1f} s, warm {full['process_s']:5.1f} s" if full
              else f"{m:16s} full   —   ", end="")
        print(f" | quick {q['process_s']:5.1f} s | ratio {full['process_s'] / q['process_s']:.2f}" if full
              else f" | quick {q['process_s']:5.1f} s", end="")
        print(f" | {'within' if full and full['process_s'] <= BUDGET_S else 'OVER' if full else '?'} budget"
              f" | slowest sections: " + ", ".join(f"{k} {v:.1f}" for k, v in top)
              + (f" | FAILED {f['failed']}" if f["failed"] else ""))
    return res


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    main(quick="--quick" in sys.argv, models=args or MODELS)
