"""Evaluate CasADi-generated C functions inside an FMU with ctypes (numpy only).

At build time (:mod:`shimmy_fmu.fmu_build`) every function an FMU needs — a mode's right-hand
side, its switching functions, the port outputs — is generated as C by CasADi, compiled into one
shared library and bundled into the FMU's resources.  :class:`CFunction` calls one of them with
preallocated buffers, so that an evaluation costs one ctypes call plus two small copies and no
allocation of ctypes objects.

Fallback when no C compiler was found at build time: the functions are stored serialised by
CasADi (``Function.serialize``) and :class:`SerializedFunction` evaluates them; that needs casadi
at run time (the build output says so and the FMU's documentation names the requirement).

Both classes take and return numpy arrays and have the same call signature ``f(*inputs) -> out``.
"""

from __future__ import annotations

import ctypes
from typing import Callable, Sequence

import numpy as np

_c_int_p = ctypes.POINTER(ctypes.c_longlong)


class CFunction:
    """One CasADi-generated C function with dense inputs and one dense output.

    Args:
        lib: the loaded shared library (``ctypes.CDLL``).
        name: the C symbol of the function (CasADi's ``Function.name()``).
        in_sizes: number of elements of each input, in order.
        out_size: number of elements of the (single, dense) output.

    Raises:
        RuntimeError: if the library has no such symbol or its work sizes cannot be read.
    """

    def __init__(self, lib: ctypes.CDLL, name: str, in_sizes: Sequence[int], out_size: int):
        self.name = name
        try:
            fn = getattr(lib, name)
            work = getattr(lib, name + "_work")
        except AttributeError as exc:
            raise RuntimeError(f"compiled library has no function '{name}' (rebuild the FMU)") from exc
        fn.restype = ctypes.c_int
        fn.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int]
        work.restype = ctypes.c_int
        sz = [ctypes.c_longlong(0) for _ in range(4)]
        if work(*[ctypes.byref(s) for s in sz]) != 0:
            raise RuntimeError(f"cannot read work sizes of compiled function '{name}'")
        n_arg, n_res, n_iw, n_w = (max(int(s.value), 1) for s in sz)
        self._fn = fn
        self.inputs = [np.zeros(max(int(n), 1)) for n in in_sizes]
        self.out = np.zeros(max(int(out_size), 1))
        self.out_size = int(out_size)
        self._arg = (ctypes.c_void_p * max(n_arg, len(in_sizes)))()
        for i, buf in enumerate(self.inputs):
            self._arg[i] = buf.ctypes.data
        self._res = (ctypes.c_void_p * max(n_res, 1))()
        self._res[0] = self.out.ctypes.data
        self._iw = np.zeros(n_iw, dtype=np.int64)
        self._w = np.zeros(n_w)
        self._iw_p = self._iw.ctypes.data
        self._w_p = self._w.ctypes.data

    def raw(self):
        """(call, input buffers, output buffer): ``call()`` evaluates with whatever the input buffers
        hold and returns the status (0 = ok).  For hot loops that update single entries in place."""
        fn, arg, res, iw, w = self._fn, self._arg, self._res, self._iw_p, self._w_p
        return (lambda: fn(arg, res, iw, w, 0)), self.inputs, self.out

    def bind(self, *fixed) -> "Callable[[np.ndarray], np.ndarray]":
        """A callable ``g(x) -> out`` with every input after the first fixed to ``fixed`` (copied now):
        what an integrator calls, without re-copying the inputs and parameters at every evaluation.
        The buffers are those of this object: calling it (or binding again) with other inputs
        changes what ``g`` sees, so every FMU instance has its own :class:`CFunction` objects."""
        fn, arg, res, iw, w = self._fn, self._arg, self._res, self._iw_p, self._w_p
        for buf, a in zip(self.inputs[1:], fixed):
            buf[: len(a)] = a
        xbuf, out, n, name = self.inputs[0], self.out, self.out_size, self.name

        def g(x):
            xbuf[: len(x)] = x
            if fn(arg, res, iw, w, 0) != 0:
                raise FloatingPointError(f"compiled function '{name}' reported an evaluation error")
            return out[:n].copy()
        return g

    def __call__(self, *args) -> np.ndarray:
        """Evaluate at the given inputs (array-likes of the declared sizes); returns a new array."""
        for buf, a in zip(self.inputs, args):
            buf[: len(a)] = a
        if self._fn(self._arg, self._res, self._iw_p, self._w_p, 0) != 0:
            raise FloatingPointError(f"compiled function '{self.name}' reported an evaluation error")
        return self.out[: self.out_size].copy()


class SerializedFunction:
    """Fallback: a CasADi function restored from its serialisation (needs casadi at run time).

    Args:
        text: the output of ``casadi.Function.serialize()``.
        out_size: number of elements of the output.
    """

    def __init__(self, text: str, out_size: int):
        import casadi  # only in the documented no-compiler fallback

        self._f = casadi.Function.deserialize(text)
        self.name = self._f.name()
        self.out_size = int(out_size)

    def __call__(self, *args) -> np.ndarray:
        out = self._f(*[np.asarray(a, dtype=float) for a in args])
        if isinstance(out, (tuple, list)):
            out = out[0]
        return np.asarray(out, dtype=float).ravel()[: self.out_size].copy()


def load_library(path: str) -> ctypes.CDLL:
    """Load a compiled function library privately (``RTLD_LOCAL``) so that two FMUs' libraries,
    even with equal symbol names, never resolve to each other's code."""
    return ctypes.CDLL(path, mode=getattr(ctypes, "RTLD_LOCAL", 0))
