"""ctypes driver of one native model component (fmu_build/native/sc_*.c) for the tests.

Compiles a component with a minimal ``sc_model.h`` (only the macros the component uses, written
here from the build's names) into a shared library in a temporary directory and calls the
interface of INTERFACES.md section C (fmu_build/native/component.h) directly, before/without the
fmi2 layer.
"""

from __future__ import annotations

import ctypes
import re
import subprocess
from pathlib import Path

import numpy as np

from shimmy_fmu.runtime.dopri_c import compile_command, find_compiler

NATIVE = Path(__file__).resolve().parent.parent / "fmu_build" / "native"


def _ident(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_]", "_", name)


def model_header(params, inputs, outputs, extra: str = "") -> str:
    """A minimal sc_model.h: counts and SC_PAR_/SC_IN_/SC_OUT_ index macros by name, plus ``extra``."""
    lines = ["#ifndef SC_MODEL_H", "#define SC_MODEL_H",
             f"#define SC_N_PARAMS {len(params)}", f"#define SC_N_INPUTS {len(inputs)}",
             f"#define SC_N_OUTPUTS {len(outputs)}"]
    for pre, names in (("SC_PAR_", params), ("SC_IN_", inputs), ("SC_OUT_", outputs)):
        lines += [f"#define {pre}{_ident(n)} {i}" for i, n in enumerate(names)]
    lines += [extra, "#endif", ""]
    return "\n".join(lines)


class Component:
    """One compiled component and one instance of it (the block is a ctypes buffer)."""

    def __init__(self, lib_path: Path, n_params: int, n_inputs: int, n_outputs: int):
        self.lib = ctypes.CDLL(str(lib_path), mode=getattr(ctypes, "RTLD_LOCAL", 0))
        L = self.lib
        dp = ctypes.POINTER(ctypes.c_double)
        L.sc_instance_size.restype = ctypes.c_size_t
        L.sc_instance_size.argtypes = [dp]
        L.sc_configure.restype = ctypes.c_int
        L.sc_configure.argtypes = [ctypes.c_void_p, dp, dp, ctypes.c_double, ctypes.c_char_p, ctypes.c_size_t]
        L.sc_set_inputs.restype = None
        L.sc_set_inputs.argtypes = [ctypes.c_void_p, dp]
        L.sc_do_step.restype = ctypes.c_int
        L.sc_do_step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_long,
                                 ctypes.c_char_p, ctypes.c_size_t]
        L.sc_outputs.restype = None
        L.sc_outputs.argtypes = [ctypes.c_void_p, dp]
        self.np_, self.ni, self.no = n_params, n_inputs, n_outputs
        self.msg = ctypes.create_string_buffer(2048)
        self.block = None
        self._out = np.zeros(n_outputs)
        self._in = np.zeros(max(n_inputs, 1))

    @staticmethod
    def _dp(a):
        return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))

    def configure(self, params, inputs, t0=0.0):
        """Allocate (zeroed) and configure; returns (status, message)."""
        self._p = np.array(params, dtype=float)
        size = self.lib.sc_instance_size(self._dp(self._p))
        self.block = ctypes.create_string_buffer(size)
        self._in[:] = inputs
        rc = self.lib.sc_configure(self.block, self._dp(self._p), self._dp(self._in), t0, self.msg, len(self.msg))
        return rc, self.msg.value.decode()

    def set_inputs(self, inputs):
        self._in[:] = inputs
        self.lib.sc_set_inputs(self.block, self._dp(self._in))

    def do_step(self, t, h, max_steps=1_000_000):
        """One step; on error the block is restored (as the fmi2 layer does); returns (status, message)."""
        saved = self.block.raw
        rc = self.lib.sc_do_step(self.block, t, h, max_steps, self.msg, len(self.msg))
        if rc != 0:
            ctypes.memmove(self.block, saved, len(saved))
        return rc, self.msg.value.decode()

    def outputs(self):
        self.lib.sc_outputs(self.block, self._dp(self._out))
        return self._out.copy()

    def get_state(self) -> bytes:
        return self.block.raw

    def set_state(self, raw: bytes) -> None:
        ctypes.memmove(self.block, raw, len(raw))


def build_component(tmp: Path, source: str, header: str, extra_sources=(), name="comp") -> Path:
    """Compile ``fmu_build/native/<source>`` with ``header`` as sc_model.h (and ``extra_sources``)
    with the FMU build's flags; returns the library path.  Raises RuntimeError with the compiler output."""
    cc = find_compiler()
    tmp = Path(tmp)
    (tmp / "sc_model.h").write_text(header)
    lib = tmp / f"lib{name}.so"
    cmd = compile_command(cc, lib, [NATIVE / source, *extra_sources])
    cmd[1:1] = ["-std=c99", "-Wall", "-Werror", f"-I{tmp}", f"-I{NATIVE}"]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"compiling {source} failed ({' '.join(map(str, cmd))}):\n{r.stderr}")
    return lib
