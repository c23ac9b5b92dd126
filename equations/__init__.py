"""shimmy_fmu.equations: the model library.  Each model is declared once, symbolically.

Models are registered by name and built lazily (building derives symbolic expressions)::

    from shimmy_fmu.equations import get_model, model_names
    m = get_model("rigid-wheel")
"""

from __future__ import annotations

import importlib
from functools import lru_cache

from shimmy_fmu.errors import UnknownModelError

from .core import Alias, Mode, Model, ModelBuilder, Parameter, ParameterLine, Variable

# name -> module that defines ``build() -> Model``.  Later models add one line here.
_REGISTRY: dict[str, str] = {
    "rigid-wheel": "shimmy_fmu.equations.rigid_wheel",
    "creep-tyre": "shimmy_fmu.equations.creep_tyre",
    "delay-tyre": "shimmy_fmu.equations.delay_tyre",
    "delay-tyre-mol": "shimmy_fmu.equations.delay_tyre_mol",
    "delay-tyre-eq17": "shimmy_fmu.equations.delay_tyre_eq17",
    "delay-tyre-eq17-ps": "shimmy_fmu.equations.delay_tyre_eq17_ps",
    "string-tyre": "shimmy_fmu.equations.string_tyre",
    "schlippe-dietrich": "shimmy_fmu.equations.schlippe_dietrich",
}


def model_names() -> list[str]:
    """Names of every registered model, in registration order."""
    return list(_REGISTRY)


@lru_cache(maxsize=None)
def get_model(name: str) -> Model:
    """The model registered as ``name``.  Raises :class:`UnknownModelError` naming the choices."""
    if name not in _REGISTRY:
        raise UnknownModelError(f"unknown model '{name}'; models: {', '.join(_REGISTRY)}")
    return importlib.import_module(_REGISTRY[name]).build()


__all__ = ["Alias", "Mode", "Model", "ModelBuilder", "Parameter", "ParameterLine", "Variable", "get_model", "model_names"]
