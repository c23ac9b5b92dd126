"""Random FMI call sequences on both runtimes, thousands of cases (issue 18 sec. 9).

Builds the five FMUs of the test suite (tests/fmu_common.py: rigid-wheel, creep-tyre and delay-tyre
towed wheels, creep-tyre and delay-tyre tyres) in both runtimes (pythonfmu, native) into a temporary
directory and runs ``--cases`` seeded random cases of ``--calls`` calls per model on both of them
(tests/fmu_fuzz.py: legal and illegal calls, NaN/inf/huge values, bad steps, get/set/serialize state,
garbage states, reset, calls after errors; the expected statuses come from an oracle written from the
FMI 2.0.4 standard).  Prints the problem counts (crashes, hangs, wrong statuses, NaN after fmi2OK,
lost states, fmi2Fatal) and the number of cases where the two runtimes answered a call differently
(status, or a value read beyond 1e-9 relative), with the first differences.  The suite runs the same
with 40 cases per model (tests/test_fmu_fuzz.py).

Run: python benchmarks/bench_fmu_fuzz.py [--cases 1000] [--calls 80] [--seed 100000]
(exit status 1 when a problem or a difference was found).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

TESTS = Path(__file__).resolve().parent.parent / "tests"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=1000, help="cases per model (each on both runtimes)")
    ap.add_argument("--calls", type=int, default=80, help="FMI calls per case")
    ap.add_argument("--seed", type=int, default=100_000, help="first seed")
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args(argv)
    sys.path.insert(0, str(TESTS))
    from fmu_common import build_all, build_all_native
    from fmu_fuzz import PAIR_KEYS, run_pairs

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        t0 = time.perf_counter()
        py = build_all(tmp / "py")
        nat = build_all_native(tmp / "nat")
        print(f"built {len(py)} pythonfmu and {len(nat)} native FMUs in {time.perf_counter() - t0:.0f} s", flush=True)
        t0 = time.perf_counter()
        out = run_pairs({k: py[k].fmu for k in PAIR_KEYS}, {k: nat[k].fmu for k in PAIR_KEYS},
                        range(a.seed, a.seed + a.cases), a.calls, tmp, workers=a.workers, timeout=24 * 3600)
        dt = time.perf_counter() - t0
    tot = out["totals"]
    print(f"fuzz both runtimes, {a.cases} cases x {len(PAIR_KEYS)} models x 2 runtimes in {dt:.0f} s: {json.dumps(tot)}")
    if out["details"]:
        print(json.dumps(out["details"][:10], indent=1)[:6000])
    bad = [k for k, v in tot.items() if k not in ("cases", "calls") and v]
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
