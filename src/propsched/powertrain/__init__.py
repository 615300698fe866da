"""Powertrain models (electric motor + controller, turboshaft, gearbox) and their files: what
the engine or motor consumes for the propeller's shaft power, the quantity the mission
schedule minimises with ``--objective fuel|electric`` (docs/guide/powertrain.md)."""

from propsched.powertrain.files import BUNDLED, load_powertrain
from propsched.powertrain.models import (
    DCMotor,
    Gearbox,
    Limits,
    MotorMap,
    Powertrain,
    Turboshaft,
    TurboshaftMap,
)

__all__ = ["BUNDLED", "DCMotor", "Gearbox", "Limits", "MotorMap", "Powertrain", "Turboshaft",
           "TurboshaftMap", "load_powertrain"]
