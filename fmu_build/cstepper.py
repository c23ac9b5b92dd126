"""The compiled Dormand–Prince stepper of single-mode FMUs: the C lives in the runtime, shared.

The C source (:data:`shimmy_fmu.runtime.dopri_c.C_TEMPLATE`) is one text used by both the FMUs
(``build_fmu(..., stepper="c")``, the default for eligible models when a compiler is found) and
the in-process :func:`shimmy_fmu.analysis.simulate.simulate` (its ``stepper`` option), compiled
with the same flags (:data:`~shimmy_fmu.runtime.dopri_c.C_FLAGS`), so an FMU and the in-process
simulation run the same integrator code.  This module keeps the build-side names.
"""

from __future__ import annotations

from shimmy_fmu.runtime.dopri_c import C_FLAGS, C_TEMPLATE, c_source, compile_command

__all__ = ["C_FLAGS", "C_TEMPLATE", "c_source", "compile_command"]
