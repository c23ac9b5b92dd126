"""shimmy_fmu.fmu_build: turns a model declaration into an FMI 2.0 co-simulation FMU.

    from shimmy_fmu.fmu_build import build_fmu
    r = build_fmu("rigid-wheel", {"l": 0.3}, kind="towed-wheel", out_dir="out/fmu")
    print(r.fmu, r.to_dict())

See :mod:`.build` for the pipeline and :mod:`.ports` for the FMU kinds and their ports.
"""

from .build import build_fmu
from .spec import BuildError, BuildResult, find_compiler, model_identifier
from .ports import KINDS, port_definition

__all__ = ["build_fmu", "BuildResult", "BuildError", "find_compiler", "model_identifier", "KINDS",
           "port_definition"]
