"""Engine with the optional compiled stepper (``build_fmu(..., stepper="c")``), numpy only.

The stepper (``fmu_build/cstepper.py``, compiled into the FMU's library) is a port of
:class:`~.integrator.DormandPrince` to C: same tableau, error norm, controller, clipping rule and
dense output, one ctypes call per communication step.  Its whole state is one float64 array
(time, step, the last step's stages), copied by :meth:`get_state`/:meth:`set_state`.  Single-mode
models without events only.
"""

from __future__ import annotations

import ctypes
import math

import numpy as np

from .fmu_engine import EngineError, OdeEngine

_ERR = {1: "non-finite derivative at the start state", 2: "step size underflow (singular or extremely stiff "
        "equations)", 3: "too many steps in one communication step", 4: "non-finite state"}


class CStepEngine(OdeEngine):
    """:class:`OdeEngine` whose integration runs in the compiled Dormand–Prince port."""

    def __init__(self, spec: dict, funcs: dict, lib):
        super().__init__(spec, funcs)
        d = ctypes.c_double
        vp = ctypes.c_void_p
        lib.shimmy_start.argtypes = [vp, vp, vp, d, vp, d, d, d]
        lib.shimmy_start.restype = ctypes.c_int
        lib.shimmy_advance.argtypes = [vp, vp, vp, d, d, vp, ctypes.c_int]
        lib.shimmy_advance.restype = ctypes.c_int
        lib.shimmy_dense.argtypes = [vp, d, vp]
        lib.shimmy_dense.restype = None
        self._lib = lib
        n = len(self.modes[self.mode]["states"])
        # fixed buffers with cached addresses (numpy's .ctypes.data costs microseconds per access)
        self.S = np.zeros(int(lib.shimmy_state_size()))
        self._xout = np.zeros(max(n, 1))
        self._xin = np.zeros(max(n, 1))
        self._ub = np.zeros(max(len(self.u), 1))
        self._pb = np.zeros(max(len(self.p), 1))
        self._S_p, self._xout_p, self._xin_p = self.S.ctypes.data, self._xout.ctypes.data, self._xin.ctypes.data
        self._ub_p, self._pb_p = self._ub.ctypes.data, self._pb.ctypes.data
        self.max_steps = int(spec.get("max_steps_per_step", 1_000_000))

    def _start(self, h0: float | None = None) -> None:
        self._ub[: len(self.u)] = self.u
        self._pb[: len(self.p)] = self.p
        self._xin[: len(self.x)] = self.x
        rc = self._lib.shimmy_start(self._ub_p, self._pb_p, self._S_p, self.t, self._xin_p, self.rtol, self.atol,
                                    0.0 if h0 is None else float(h0))
        if rc:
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
        self._start(h0=float(self.S[1]))

    def state_at(self, t: float) -> np.ndarray:
        if t == self.t:
            return self.x.copy()
        self._lib.shimmy_dense(self._S_p, float(t), self._xin_p)
        return self._xin.copy()

    def advance(self, t_end: float) -> None:
        limit = self.t_stop if self.t_stop > t_end else t_end
        rc = self._lib.shimmy_advance(self._ub_p, self._pb_p, self._S_p, float(t_end), float(limit), self._xout_p,
                                      self.max_steps)
        if rc:
            raise EngineError(f"compiled stepper failed between t={self.t:g} and {t_end:g}: {_ERR.get(rc, rc)}; "
                              f"check the model/state or loosen rtol/atol")
        self.t = float(t_end)
        self.x = self._xout.copy()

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
        self._ub[: len(self.u)] = self.u
        self._pb[: len(self.p)] = self.p
        self.rtol, self.atol, self.t_stop = float(s["rtol"]), float(s["atol"]), float(s["t_stop"])
        self.n_events = int(s["n_events"])
        self.event_log = list(s["event_log"])
        if not math.isfinite(self.t):
            raise EngineError("restored state has a non-finite time")
