"""Cost and memory of the delay tyre's contact-line memory (shimmy_fmu.runtime.contact_memory).

Run: ``python benchmarks/bench_contact_memory.py [--steps 1000000]``.  Prints, measured side by
side in one run:

1. µs per torque evaluation against the resolution N, for the memory's O(1) evaluation (prefix
   moments) and for a direct O(N) numpy quadrature of the same polyline (the obvious vectorised
   alternative), and their ratio;
2. µs per simulation step (``TowedCaster.step``: one RK4 step = 4 torque evaluations, 4 calls of
   a plain-Python right-hand side, one commit) against N, and its ratio to an empty Python
   method call (the floor of any pythonfmu ``doStep``);
3. memory after 10³ and after 10⁶ steps at 1 ms (buffer bytes, kept points, Python's allocated
   block count, resident set size): they must be equal (the block count may move by a few
   blocks of interpreter bookkeeping; a leak would add one or more per step).

Writes nothing.
"""

from __future__ import annotations

import argparse
import gc
import math
import sys
import timeit

import numpy as np

from shimmy_fmu.runtime.contact_memory import DEFAULT_N, ContactMemory, TowedCaster, wheel_centre

A, L, C, I_A = 0.05, 0.15, 2.0e5, 0.5


def _rss_kb() -> int:
    try:
        with open("/proc/self/statm") as fh:
            import os
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") // 1024
    except OSError:
        return -1


def _warm_memory(n: int) -> tuple[ContactMemory, tuple[float, float, float]]:
    mem = ContactMemory(A, n)
    X, Y = wheel_centre(0.0, 0.0, 0.0, L)
    mem.reset_straight(X, Y, 0.0)
    for i in range(1, 2001):
        xi = i * 1e-3
        psi = 0.05 * math.sin(20 * xi)
        X, Y = wheel_centre(xi, 0.0, psi, L)
        mem.commit(X, Y, psi)
    return mem, (X, Y, psi)


def _direct_quadrature(mem: ContactMemory, X: float, Y: float, psi: float) -> float:
    """The same line integrals by a vectorised pass over all kept points (O(N))."""
    pts = mem.points()
    c, s = math.cos(psi), math.sin(psi)
    d = pts - (X, Y)
    x = np.append(d @ (c, s), mem.a)
    q = np.append(d @ (-s, c), 0.0)
    x0, x1, q0, q1 = x[:-1], x[1:], q[:-1], q[1:]
    xa, xb = np.clip(x0, -mem.a, None), np.clip(x1, -mem.a, None)
    f0 = np.where(x1 != x0, (xa - x0) / np.where(x1 != x0, x1 - x0, 1.0), 0.0)
    f1 = np.where(x1 != x0, (xb - x0) / np.where(x1 != x0, x1 - x0, 1.0), 0.0)
    qa, qb = q0 + f0 * (q1 - q0), q0 + f1 * (q1 - q0)
    dx, dq = xb - xa, qb - qa
    F = np.sum(dx * (qa + qb) / 2)
    M = np.sum(dx * (xa * qa + 0.5 * (xa * dq + dx * qa) + dx * dq / 3))
    return C * (M - L * F)


def bench_evaluation(Ns) -> None:
    print("1. torque evaluation (µs per call)")
    print(f"   {'N':>5} {'O(1) memory':>12} {'O(N) numpy':>12} {'ratio':>7} {'|diff|/|M|':>11}")
    for n in Ns:
        mem, (X, Y, psi) = _warm_memory(n)
        xi = 2.0
        t1 = min(timeit.repeat(lambda: mem.caster_torque(xi, 0.0, psi, L, C), number=20000, repeat=3)) / 20000
        t2 = min(timeit.repeat(lambda: _direct_quadrature(mem, X, Y, psi), number=2000, repeat=3)) / 2000
        m1, m2 = mem.caster_torque(xi, 0.0, psi, L, C), _direct_quadrature(mem, X, Y, psi)
        print(f"   {n:>5} {t1 * 1e6:12.2f} {t2 * 1e6:12.2f} {t2 / t1:7.1f} {abs(m1 - m2) / abs(m2):11.1e}")


class _Empty:
    def do_step(self, t, dt):
        return True


def _omega_dot(psi, Om, M, v):
    return M / I_A


def bench_step(Ns) -> None:
    print("2. simulation step (RK4 + commit, 1 ms, v = 1 m/s; µs per step)")
    e = _Empty()
    t0 = min(timeit.repeat(lambda: e.do_step(0.0, 1e-3), number=200000, repeat=3)) / 200000
    print(f"   empty Python method call: {t0 * 1e6:.3f} µs")
    print(f"   {'N':>5} {'step':>9} {'ratio to empty call':>20} {'points/step':>12}")
    for n in Ns:
        cas = TowedCaster(A, L, C, _omega_dot, n=n, psi=0.01)
        for _ in range(500):
            cas.step(1e-3, 1.0)
        ts = min(timeit.repeat(lambda: cas.step(1e-3, 1.0), number=3000, repeat=3)) / 3000
        print(f"   {n:>5} {ts * 1e6:9.2f} {ts / t0:20.1f} {1e-3 / cas.memory.ds:12.2f}")


def bench_memory(steps: int) -> None:
    # at the double-Hopf point P (V = 0.1319, L = 0.305) the oscillation neither dies out nor
    # grows, so the run exercises the memory for the whole time (no decay into subnormal numbers)
    l = 0.3049525 * A
    alpha = math.sqrt(2 * A * C * (l * l + A * A / 3) / I_A)
    v = 2 * A * alpha * 0.13191652
    print(f"3. memory after 10^3 and after {steps:.0e} steps (1 ms, at P: v = {v:.4f} m/s, N = {DEFAULT_N})")
    cas = TowedCaster(A, l, C, _omega_dot, n=DEFAULT_N, psi=0.01)

    def snap():
        gc.collect()
        mem = cas.memory
        return {"buffer bytes": mem.nbytes(), "kept points": mem.n_points, "capacity": mem.capacity,
                "allocated blocks": sys.getallocatedblocks(), "RSS kB": _rss_kb()}
    for _ in range(1000):
        cas.step(1e-3, v)
    a = snap()
    for _ in range(steps - 1000):
        cas.step(1e-3, v)
    b = snap()
    for k in a:
        print(f"   {k:>17}: {a[k]:>10} -> {b[k]:>10}  ({'equal' if a[k] == b[k] else 'differs'})")
    print(f"   psi(t_end) = {cas.y[0]:.3e} rad, king pin at {cas.y[2]:.1f} m")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=1_000_000, help="steps for the memory test (default 1e6)")
    args = ap.parse_args(argv)
    Ns = (32, 64, 128, 256, 512)
    bench_evaluation(Ns)
    bench_step(Ns)
    bench_memory(max(args.steps, 2000))


if __name__ == "__main__":
    main()
