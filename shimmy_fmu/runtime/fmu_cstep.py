"""Engine with the compiled stepper (``build_fmu(..., stepper="c")``, the default for single-mode
models without events when a C compiler is found), numpy only.

The stepper is the C Dormand–Prince of :mod:`.dopri_c`, compiled into the FMU's library with the
same source and flags as the in-process simulation's (so an FMU stepped on simulate's sample grid
t0 + k·dt with its stop time at simulate's ``t_end`` takes the same steps and returns the same
numbers, when its right-hand side evaluates to the declaration's: for the creep-tyre towed wheel
with the king-pin velocity at 0, see fmu_build/ports.py; on other grids they agree to ~1e-14).  One
ctypes call per communication step; its whole state is one float64 array (time, proposed step,
the last step's stages), copied by :meth:`CStepEngine.get_state` / :meth:`CStepEngine.set_state`.
"""

from __future__ import annotations

import math

import numpy as np

from .dopri_c import ERRORS, CDormandPrince
from .fmu_engine import EngineError, OdeEngine


class CStepEngine(OdeEngine):
    """:class:`OdeEngine` whose integration runs in the compiled Dormand–Prince.

    Args:
        spec: the build-time specification.
        funcs: name -> compiled function (outputs are still evaluated through them).
        lib: the FMU's loaded library (holds the stepper and the right-hand side).
    """

    def __init__(self, spec: dict, funcs: dict, lib):
        super().__init__(spec, funcs)
        n = len(self.modes[self.mode]["states"])
        self.c = CDormandPrince(lib, n, len(self.u), len(self.p))
        self.S = self.c.S
        self.max_steps = int(spec.get("max_steps_per_step", 1_000_000))

    def _start(self, h0: float | None = None) -> None:
        self.c.set_inputs(self.u, self.p)
        if self.c.start(self.t, self.x, self.rtol, self.atol, h0):
            raise EngineError(f"non-finite derivative at t={self.t:g} (state {self.x.tolist()}); check parameters "
                              f"and initial state")
        self.pending = None

    def set_inputs(self, u, p_inputs) -> None:
        u = np.asarray(u, dtype=float)
        changed = u.tobytes() != self.u.tobytes()
        for k, v in p_inputs.items():
            if float(v) != self.p[self.p_names.index(k)]:
                changed = True
        if not changed:
            return
        self.u = np.array(u, dtype=float)
        for k, v in p_inputs.items():
            self.p[self.p_names.index(k)] = float(v)
        # restart where the inputs changed, with the step size the error control had reached
        self._start(h0=self.c.h)

    def state_at(self, t: float) -> np.ndarray:
        if t == self.t:
            return self.x.copy()
        return self.c.dense(t)

    def advance(self, t_end: float) -> None:
        limit = self.t_stop if self.t_stop > t_end else t_end
        rc = self.c.advance(float(t_end), float(limit), self.max_steps)
        if rc:
            raise EngineError(f"compiled stepper failed between t={self.t:g} and {t_end:g}: {ERRORS.get(rc, rc)} "
                              f"(at most {self.max_steps} internal steps per communication step); check the "
                              f"model/state, use a smaller communication step or loosen rtol/atol")
        self.t = float(t_end)
        self.x = self.c.result()

    def get_state(self) -> dict:
        return {"t": self.t, "x": self.x.copy(), "mode": self.mode, "p": self.p.copy(), "u": self.u.copy(),
                "S": self.S.copy(), "rtol": self.rtol, "atol": self.atol, "t_stop": self.t_stop,
                "n_events": self.n_events, "event_log": list(self.event_log)}

    def set_state(self, s: dict) -> None:
        self.t = float(s["t"])
        self.x = np.array(s["x"], dtype=float).copy()
        self.mode = s["mode"]
        self.p = np.array(s["p"], dtype=float).copy()
        self.u = np.array(s["u"], dtype=float).copy()
        self.S[:] = np.asarray(s["S"], dtype=float)
        self.c.set_inputs(self.u, self.p)
        self.rtol, self.atol, self.t_stop = float(s["rtol"]), float(s["atol"]), float(s["t_stop"])
        self.n_events = int(s["n_events"])
        self.event_log = list(s["event_log"])
        if not math.isfinite(self.t):
            raise EngineError("restored state has a non-finite time")
