"""shimmy_fmu.harness: co-simulation of FMI 2.0 co-simulation FMUs with fmpy.

Scenarios (a TOML file: FMUs, connections, experiment; see examples/scenarios/) are loaded,
validated against the FMUs' model descriptions and run::

    from shimmy_fmu.harness import load_scenario, validate_scenario, run_scenario
    s = load_scenario("examples/scenarios/creep_tyre_on_caster.toml", overrides={"car.l": 0.21})
    for p in validate_scenario(s):
        print(p)
    r = run_scenario(s, out_dir="out/cosim")      # CosimResult: r.status, r.time, r["car.psi"]

``cosimulate(fmus, connections, t_end=..., step=...)`` is the keyword form of the same master.
"""

from .cosim import CosimResult, cosimulate, coupling_phase, dominant_omega, run_scenario
from .scenario import (Problem, Scenario, ScenarioError, load_scenario, register_model, validate_scenario)
from . import ssp as _ssp  # noqa: F401  (registers the .ssp scenario reader)
from .vehicle import caster_vehicle_model
from .vehicles import register_vehicles

register_vehicles()   # kingpin-vehicle, nose-gear, car-caravan (issue 10 sec. 5)

__all__ = ["load_scenario", "validate_scenario", "run_scenario", "CosimResult", "ScenarioError", "Problem",
           "Scenario", "register_model", "cosimulate", "coupling_phase", "dominant_omega", "caster_vehicle_model"]
