"""FMUs of ``string-tyre`` (issue 20 §5): the towed wheel with the leading-point-path memory inside.

Where the expected numbers come from:

* the **in-process reference** :func:`shimmy_fmu.analysis.dde.string_simulate.simulate_string` (the
  analysis layer's code: its own right-hand side in numpy and its own uniform-grid memory, not the
  FMU's engine, slave and generated C), run with the same RK4 step;
* the **FMI 2.0 standard** (FMU state functions, §2.1.8): a state taken, restored and re-stepped gives the
  same continuation, and so does its serialised form in a fresh instance — bit for bit, since the
  same code runs on the same numbers.

Kind ``tyre`` (the memory by rolled distance, safe at standstill): tests/test_string_tyre_kind.py.
"""

from __future__ import annotations

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.validation import validate_fmu

from fmu_common import STRING_P, Loop  # noqa: E402  (fixtures ``fmus``, ``native_fmus``: conftest.py)

RUNTIMES = ["pythonfmu", "native"]


def _fmu(request, runtime, key="string"):
    return request.getfixturevalue("fmus" if runtime == "pythonfmu" else "native_fmus")[key].fmu


@pytest.fixture(scope="module")
def reference():
    from shimmy_fmu.analysis.dde.string_simulate import simulate_string

    return simulate_string(params=STRING_P, t_end=0.1, init={"psi": 0.02})


@pytest.mark.parametrize("runtime", RUNTIMES)
def test_towed_wheel_fmu_reproduces_string_simulate(request, runtime, reference):
    """ψ0 = 0.02 at v = 5 m/s over 0.1 s (2.5 delays 2a/v), communication step 10 reference steps cut into
    10 sub-steps by dt_max: the same RK4 on the same contact line, so the agreement is to round-off
    (1e-12 rad in ψ, 1e-10 rad/s in Ω, 1e-13 m in q1, 1e-9 relative in M_memory, where the Newton
    tolerance 1e-13 m on the contact positions times c·l·2a ≈ 1e-9 N m is the limit; measured
    5e-14 rad, 3e-12 rad/s, 8e-15 m, 1.5e-11 relative)."""
    fmu = _fmu(request, runtime)
    assert validate_fmu(str(fmu)) == []
    T = 0.1
    sim = reference
    dt = sim.options["dt"]
    h = 10 * dt
    res = simulate_fmu(str(fmu), stop_time=T, output_interval=h, step_size=h,
                       start_values={"psi_0": 0.02, "dt_max": dt * (1 + 1e-9)})
    j = np.searchsorted(sim.t, res["time"] - 1e-12)
    assert len(res) == 51 and np.max(np.abs(sim.t[j] - res["time"])) < 1e-12
    assert np.max(np.abs(sim.psi[j] - res["psi"])) < 1e-12
    assert np.max(np.abs(sim.Omega[j] - res["psi_dot"])) < 1e-10
    assert np.max(np.abs(sim.q1[j] - res["q1"])) < 1e-13
    scale = np.max(np.abs(sim.M_memory))
    assert scale > 10 and np.max(np.abs(sim.M_memory[j] - res["M_memory"])) < 1e-9 * scale


@pytest.mark.parametrize("runtime", RUNTIMES)
def test_state_restore_and_serialisation_continue_identically(request, runtime):
    """Steps of 4 ms with a speed change and a lateral king-pin velocity: the FMU state taken at
    t = 40 ms (memory included) restored in the same instance, and its serialised bytes
    (fmu_build/c/STATE_FORMAT.md: magic SHIMMYS1) deserialised into a fresh instance, both re-step the
    next 10 steps to exactly the outputs of the first continuation; a state with a flipped payload
    byte is refused (checksum) and the instance goes on unchanged."""
    fmu = _fmu(request, runtime)
    A = Loop(fmu, "a")
    A.init(psi_0=0.02)
    names = ["psi", "psi_dot", "q1", "q_trailing", "M_memory", "F_y"]
    h = 4e-3
    for k in range(10):
        if k == 3:
            A.set(v=6.0)
        if k == 6:
            A.set(y_A_dot=0.05)
        A.step(h)
    st = A.s.getFMUstate()
    blob = A.s.serializeFMUstate(st)
    assert bytes(blob[:8]) == b"SHIMMYS1"
    t_saved = A.t

    def cont(L):
        out = []
        for _ in range(10):
            L.step(h)
            out.append(L.get(*names))
        return out

    first = cont(A)
    A.s.setFMUstate(st)
    A.t = t_saved
    again = cont(A)
    assert again == first
    B = Loop(fmu, "b")
    B.init(psi_0=0.0)
    bad = bytearray(blob)
    bad[-1] ^= 1
    from fmu_common import status_of
    assert status_of(lambda: B.s.deSerializeFMUstate(bytes(bad))) == 3
    B.s.setFMUstate(B.s.deSerializeFMUstate(blob))
    B.t = t_saved
    assert cont(B) == first
    assert all(np.isfinite(first).ravel()) and first[0] != first[-1]
    A.s.freeFMUstate(st)
    A.close()
    B.close()


def _start(L, start):
    if "history_points" in start:
        start = dict(start)
        L.s.setInteger([L.vr["history_points"]], [int(start.pop("history_points"))])
    L.init(**start)


def _run(fmu, start, h, n, changes=None, names=("psi", "psi_dot", "q1", "M_memory")):
    L = Loop(fmu)
    _start(L, start)
    out = []
    for k in range(n):
        if changes and k in changes:
            L.set(**changes[k])
        L.step(h)
        out.append(L.get(*names))
    L.close()
    return np.array(out)


def test_bounded_memory_drops_only_what_the_contact_line_no_longer_needs(native_fmus):
    """Native FMU, 0.4 s at 5 m/s (2000 sub-steps) with history_points = 512 (the contact line needs
    2a/v = 200 sub-steps, a cut keeps 2·2a/v + 4 sub-steps): the path is cut and the x origin moved
    many times, and the trajectory equals the run with the default 4096 points (no cut in 0.4 s) to round-off (1e-12 rad, 1e-9 relative in
    M_memory: the moved origin changes the last bits of the positions).  Then the speed falls to 0.5 m/s:
    the delay 2a/v = 0.4 s needs 2000 points, more than 512 hold: fmi2Error naming history_points."""
    from fmu_common import status_of

    fmu = native_fmus["string"].fmu
    big = _run(fmu, {"psi_0": 0.02}, 4e-3, 100)
    small = _run(fmu, {"psi_0": 0.02, "history_points": 512}, 4e-3, 100)
    assert np.max(np.abs(big[:, 0] - small[:, 0])) < 1e-12
    assert np.max(np.abs(big[:, 3] - small[:, 3])) < 1e-9 * np.max(np.abs(big[:, 3]))
    L = Loop(fmu)
    _start(L, {"psi_0": 0.02, "history_points": 512})
    for _ in range(20):
        L.step(4e-3)
    L.set(v=0.5)
    st = [status_of(lambda: L.step(4e-3)) for _ in range(60)]
    assert 3 in st, st
    assert "history_points" in L.messages()
