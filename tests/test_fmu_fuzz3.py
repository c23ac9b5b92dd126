"""The FMI 3.0 co-simulation state table checked entry by entry, and the FMI 3.0 CS call sequences fuzzed
(issue 19 item 5), over the FMI 3.0 builds of the models of tests/test_fmi3.py CASES.

The expected statuses come from the FMI 3.0 specification's text (tests/fmu_fuzz3.py: ALLOWED, with the
section of every entry, and the commit of modelica/fmi-standard it was read from), not from
fmu_build/native/fmi3_native.c.  The FMUs are built once (module fixture, linux64 only).  Default:
SHIMMY_FUZZ3_CASES=3 random cases of SHIMMY_FUZZ3_CALLS=80 calls per FMU, all the cases of one FMU in one
subprocess (a crash names the FMU, a hang is a process not done within its timeout).  Run with -s for
the figures and the table.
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
sys.path.insert(0, str(HERE))
import fmu_fuzz3  # noqa: E402

pytestmark = pytest.mark.xdist_group("fmi3_fuzz")

CASES = int(os.environ.get("SHIMMY_FUZZ3_CASES", "3"))
CALLS = int(os.environ.get("SHIMMY_FUZZ3_CALLS", "80"))
TIMEOUT = 300   # a process still running then is a hang (generous: a shared machine)


@pytest.fixture(scope="module")
def fmus3(fmi3_fmus):
    """key -> FMI 3.0 CS FMU path: the session's FMI 3.0 builds (conftest ``fmi3_fmus``, the models, kinds
    and parameters of tests/test_fmi3.py)."""
    return {key: r.fmu for key, r in fmi3_fmus.items()}


def _run(case: dict, tmp: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    try:
        r = subprocess.run([sys.executable, str(HERE / "fmu_fuzz3.py"), json.dumps(case)], capture_output=True,
                           text=True, timeout=TIMEOUT, cwd=str(tmp), env=env)
    except subprocess.TimeoutExpired:
        return {"case": case, "hang": True}
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith("FUZZ ")]
    if r.returncode != 0 or not lines:
        return {"case": case, "crash": True, "returncode": r.returncode, "stderr": r.stderr[-2000:]}
    return {"case": case, **json.loads(lines[-1][5:])}


def _print_table(table: dict) -> None:
    states = list(fmu_fuzz3.DRIVE)
    short = {"allowed": "ok", "refused": "ERR", "either": "?"}
    print("\n" + " | ".join(["function"] + states))
    for f, row in table.items():
        print(" | ".join([f] + [short[row[s]] for s in states]))


def test_fmi3_cs_state_table_entry_by_entry(fmus3):
    """Every FMI 3.0 function for co-simulation without event mode (tests/fmu_fuzz3.py ALLOWED: the
    standard's sections 2.3 and 4.2, every entry cited) in every state the FMU can be driven into
    (Instantiated, InitializationMode, StepMode before and after a step, Terminated by fmi3Terminate and by
    an fmi3Error, sec. 2.3.1), and the set of every variable by its causality, variability and initial:
    accepted exactly where the standard allows it, elsewhere fmi3Error with a logged fmi3Error message,
    no value changed, the FMU then in Terminated (gets allowed, doStep refused, reset recovers).  The
    capability flags the refused optional functions rely on (providesDirectionalDerivatives, ...) are
    those of each modelDescription; fmi3InstantiateModelExchange/ScheduledExecution give no instance
    (no <ModelExchange>/<ScheduledExecution>), a wrong instantiation token neither, nor
    fmi3InstantiateCoSimulation with eventModeUsed = fmi3True (hasEventMode = false, sec. 2.3.1: "the FMU
    must raise an error"; accepted before this test, fixed in fmi3_native.c)."""
    problems, cells, first = [], 0, None
    for key, path in fmus3.items():
        res = fmu_fuzz3.check_table(str(path))
        cells += res["cells"]
        assert res["capabilities"] == fmu_fuzz3.CAPABILITIES, key
        problems += [f"{key}: {p}" for p in res["problems"]]
        problems += [f"{key}: {p}" for p in fmu_fuzz3.check_instantiate(str(path))]
        first = first or res["table"]
    _print_table(first)
    print(f"state table: {cells} cells over {len(fmus3)} FMUs, {len(problems)} problems")
    assert not problems, "\n".join(problems[:40])
    # the table is not vacuous: every state has allowed and refused calls, every function is refused
    # somewhere (doStep outside StepMode, ...) or allowed everywhere (the FMU-state functions, reset)
    states = list(fmu_fuzz3.DRIVE)
    assert all({"allowed", "refused"} <= {first[f][s] for f in first} for s in states)


def test_fuzz_fmi3_cs_call_sequences(fmus3, tmp_path):
    """Seeded random FMI 3.0 CS call sequences (calls out of order, NaN/inf values, bad step sizes and
    communication points, invalid value references, out-of-bounds parameters, garbage/truncated/foreign
    serialized states, calls never allowed) on every FMU, the oracle of tests/fmu_fuzz3.py: 0 crashes, 0
    hangs, 0 wrong statuses, 0 NaN after fmi3OK, 0 lost states, 0 fmi3Fatal."""
    marker = Path("/tmp/shimmy_fuzz_pwned")
    if marker.exists():
        marker.unlink()
    paths = list(fmus3.values())
    # every other case also gets the serialized state of another FMU (the "foreign" bytes)
    cases = [{"fmu": str(p), "kind": "cases", "calls": CALLS,
              "cases": [{"seed": 3000 + 100 * i + k, "foreign": str(paths[(i + 1) % len(paths)]) if k % 2 == 0
                         else None} for k in range(CASES)]} for i, p in enumerate(paths)]
    with ThreadPoolExecutor(max_workers=2) as pool:
        results = list(pool.map(lambda c: _run(c, tmp_path), cases))
    totals = {"fmus": len(paths), "cases": len(paths) * CASES, "calls": 0, "crashes": 0, "hangs": 0,
              "wrong_status": 0, "nan_after_ok": 0, "lost_state": 0, "fatal": 0}
    details, slowest = [], (0.0, "")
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
            details.append({"fmu": Path(r["case"]["fmu"]).name, **r["details"]})
        if r["slowest_s"] > slowest[0]:
            slowest = (r["slowest_s"], f"{Path(r['case']['fmu']).name}: {r['slowest_call']}")
    print(f"\nfuzz FMI 3.0 CS: {json.dumps(totals)}; slowest call {slowest[0]:.4f} s ({slowest[1]})")
    assert not marker.exists(), "a deserialised state ran code"
    assert all(totals[k] == 0 for k in ("crashes", "hangs", "wrong_status", "nan_after_ok", "lost_state", "fatal")), \
        json.dumps(details, indent=1)[:6000]
    assert totals["calls"] >= len(paths) * CASES * CALLS
