"""Front door for simulation: ``simulate``, ``simulate_batch``, the methods and the results.

Methods (:mod:`magswim.simulate.methods`) integrate single problems and batches themselves;
:data:`METHOD_NAMES` is the one registry of their names (Python API, TOML config, CLI).
"""

from .api import DEFAULT_BATCH_METHOD, DEFAULT_METHOD, simulate, simulate_batch
from .methods import (
    METHOD_NAMES,
    RK4,
    Dop853,
    Dopri5,
    ExplicitRK,
    IntegrationError,
    Method,
    Radau5,
    Scipy,
    canonical_method_name,
    method_from_name,
)
from .trajectory import BatchTrajectory, Trajectory, load_trajectory

__all__ = [
    "DEFAULT_BATCH_METHOD",
    "DEFAULT_METHOD",
    "METHOD_NAMES",
    "RK4",
    "BatchTrajectory",
    "Dop853",
    "Dopri5",
    "ExplicitRK",
    "IntegrationError",
    "Method",
    "Radau5",
    "Scipy",
    "Trajectory",
    "canonical_method_name",
    "load_trajectory",
    "method_from_name",
    "simulate",
    "simulate_batch",
]
