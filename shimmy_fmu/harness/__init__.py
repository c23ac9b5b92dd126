"""shimmy_fmu.harness: co-simulation of FMUs with fmpy (``cosimulate``) and a small test vehicle.

    from shimmy_fmu.harness import cosimulate
    r = cosimulate({"tyre": tyre_fmu, "car": vehicle_fmu},
                   [("car.vx", "tyre.vx"), ..., ("tyre.Fy", "car.Fy")], t_end=1.0, step=1e-3)
"""

from .cosim import CosimResult, cosimulate
from .vehicle import caster_vehicle_model

__all__ = ["cosimulate", "CosimResult", "caster_vehicle_model"]
