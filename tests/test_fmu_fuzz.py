"""Fuzzing the FMI call sequence of every FMU (issue 13 sec. 4): seeded, bounded in time, the random cases
of each FMU in a process of their own, each case a fresh instance, and the long run in another
(tests/fmu_fuzz.py runs them; its docstring says where the expected statuses come from: an oracle
written from the FMI 2.0.4 standard and the modelDescription, not from the FMU's guard).

Targets: 0 crashes (a process that dies: the FMU and its seeds are named), 0 hangs (one that does not
end within its timeout),
0 wrong statuses, 0 NaN outputs with fmi2OK, 0 lost states (outputs not restored bit for bit by
setFMUstate, a serialisation round trip that changes the bytes, a refused deserialisation that
changes the outputs).  Default: SHIMMY_FUZZ_CASES=4 random cases of 80 calls per FMU and one 10^5-step
run; set SHIMMY_FUZZ_CASES (and SHIMMY_FUZZ_CALLS, SHIMMY_FUZZ_LONG=all for a long run of every FMU)
for a longer fuzz.  Run with -s to see the figures.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent

#: the FMU sets to fuzz: runtime name -> function of pytest's ``request`` returning FMU paths.
#: Adding a runtime (e.g. the native C FMUs) is one line here.
RUNTIMES = {
    "pythonfmu": lambda request: [r.fmu for r in request.getfixturevalue("fmus").values()],
    "native": lambda request: [r.fmu for r in request.getfixturevalue("native_fmus").values()],
}

CASES = int(os.environ.get("SHIMMY_FUZZ_CASES", "4"))
CALLS = int(os.environ.get("SHIMMY_FUZZ_CALLS", "80"))
LONG_ALL = os.environ.get("SHIMMY_FUZZ_LONG", "") == "all"
TIMEOUT_RANDOM, TIMEOUT_LONG = 120, 600   # a case still running then is a hang (generous: shared machine)


def _run_case(case: dict, tmp: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    timeout = TIMEOUT_LONG if case["kind"] == "long" else TIMEOUT_RANDOM
    try:
        r = subprocess.run([sys.executable, str(HERE / "fmu_fuzz.py"), json.dumps(case)], capture_output=True,
                           text=True, timeout=timeout, cwd=str(tmp), env=env)
    except subprocess.TimeoutExpired:
        return {"case": case, "hang": True}
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith("FUZZ ")]
    if r.returncode != 0 or not lines:
        return {"case": case, "crash": True, "returncode": r.returncode, "stderr": r.stderr[-2000:]}
    return {"case": case, **json.loads(lines[-1][5:])}


def _cases(paths: list[Path]) -> list[dict]:
    """The long run(s) first (one worker runs them while the other takes the random cases); the random cases
    of one FMU in one process (a fresh instance each: a process per case cost more than the case)."""
    cases = []
    for i, p in enumerate(paths):
        other = paths[(i + 1) % len(paths)] if len(paths) > 1 else None
        cases.append({"fmu": str(p), "kind": "cases", "calls": CALLS, "seeds": [1000 * i + k for k in range(CASES)],
                      "cases": [{"seed": 1000 * i + k, "foreign": str(other) if other and k % 2 == 0 else None}
                                for k in range(CASES)]})
    longs = paths if LONG_ALL else [next((p for p in paths if "delay_tyre_tyre" in p.name), paths[0])]
    return [{"fmu": str(p), "kind": "long", "seed": 0, "steps": 100_000} for p in longs] + cases


@pytest.mark.parametrize("runtime", sorted(RUNTIMES))
def test_fuzz_fmi_call_sequences(runtime, request, tmp_path):
    """Every case of the fuzzer over every FMU of the runtime: 0 crashes, 0 hangs, 0 wrong statuses,
    0 NaN after fmi2OK, 0 lost states, 0 fmi2Fatal; the 10^5-step run's resident memory grows by less
    than 8 MiB after its first tenth (a leak of one small Python object, ~100 bytes, per step would
    show 10 MB)."""
    paths = [Path(p) for p in RUNTIMES[runtime](request)]
    marker = Path("/tmp/shimmy_fuzz_pwned")
    if marker.exists():
        marker.unlink()
    cases = _cases(paths)
    with ThreadPoolExecutor(max_workers=2) as pool:
        results = list(pool.map(lambda c: _run_case(c, tmp_path), cases))
    totals = {"cases": sum(len(r["case"].get("cases", [0])) for r in results), "calls": 0, "crashes": 0, "hangs": 0, "wrong_status": 0, "nan_after_ok": 0,
              "lost_state": 0, "fatal": 0}
    details = []
    slowest = (0.0, "")
    for r in results:
        totals["crashes"] += bool(r.get("crash"))
        totals["hangs"] += bool(r.get("hang"))
        if r.get("crash") or r.get("hang"):
            details.append(r)
            continue
        totals["calls"] += r["calls"]
        for k, n in r["counts"].items():
            totals[k] += n
        if r["details"]:
            details.append({"fmu": Path(r["case"]["fmu"]).name, "seeds": r["case"].get("seeds", r["case"]["seed"]),
                            **r["details"]})
        if r["slowest_s"] > slowest[0]:
            slowest = (r["slowest_s"], f"{Path(r['case']['fmu']).name}: {r['slowest_call']}")
    longs = [r for r in results if r["case"]["kind"] == "long" and "rss_kib" in r]
    growth = [(Path(r["case"]["fmu"]).name, (r["rss_kib"][-1] - r["rss_kib"][1]) / 1024) for r in longs]
    print(f"\nfuzz {runtime}: {json.dumps(totals)}; slowest call {slowest[0]:.3f} s ({slowest[1]}); "
          f"10^5-step RSS growth after the first tenth [MiB]: {[(n, round(g, 2)) for n, g in growth]}")
    assert not marker.exists(), "a deserialised state ran code"
    assert all(totals[k] == 0 for k in ("crashes", "hangs", "wrong_status", "nan_after_ok", "lost_state", "fatal")), \
        json.dumps(details, indent=1)[:6000]
    assert longs and all(g < 8.0 for _, g in growth), growth


#: the cross-runtime fuzz (issue 18 sec. 9): SHIMMY_FUZZ_PAIR_CASES seeds per model (default 40: 200 cases
#: per runtime over the five models), each run on both runtimes' FMU of the model
PAIR_CASES = int(os.environ.get("SHIMMY_FUZZ_PAIR_CASES", "40"))
PAIR_KEYS = ("rigid", "creep", "creep_tyre", "delay", "delay_tyre")
sys.path.insert(0, str(HERE))


def test_fuzz_both_runtimes_give_the_same_answers(fmus, native_fmus, tmp_path):
    """The same seeded random call sequences (legal and illegal calls, get/set/serialize state, reset, sets
    and steps after errors) on the pythonfmu and the native FMU of each model: 0 crashes, hangs, wrong
    statuses (the oracle of tests/fmu_fuzz.py, from the standard), NaN after fmi2OK, lost states, and
    the two runtimes answer every call with the same status and read the same values (to 1e-9
    relative: they agree bit for bit but for the sliding rigid wheel, ~1e-13)."""
    from fmu_fuzz import run_pairs

    out = run_pairs({k: fmus[k].fmu for k in PAIR_KEYS}, {k: native_fmus[k].fmu for k in PAIR_KEYS},
                    range(5000, 5000 + PAIR_CASES), CALLS, tmp_path, timeout=TIMEOUT_LONG * 3)
    print(f"\nfuzz both runtimes: {json.dumps(out['totals'])}")
    assert all(v == 0 for k, v in out["totals"].items() if k not in ("cases", "calls")), \
        json.dumps(out["details"], indent=1)[:6000]
