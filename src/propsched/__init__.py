"""propsched: propeller design, blade dynamics and minimum-energy rpm/pitch mission scheduling.

Method after Oliveira et al., "Propeller Design Optimization and an Evaluation of Variable
Rotational Speed Flight Operation Under Structural Vibration Constraints", Machines 2025, 13, 490.

The Python API (:mod:`propsched.api`) is available from the package itself::

    from propsched import load_propeller, analyze, design_propeller, campbell, schedule_mission

Its names are loaded on first use (module ``__getattr__``), so ``import propsched`` stays light
and the CLI starts without SciPy, pandas or CasADi.
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

#: the public API, re-exported lazily from propsched.api
__all__ = ["Analysis", "CampbellRun", "DesignStudy", "Limits", "Material", "Mission",
           "NogoBand", "Propeller", "ScheduleResult", "UserError", "__version__", "analyze",
           "analyze_point", "campbell", "configure", "design_propeller", "load_mission",
           "load_nogo",
           "load_propeller", "schedule_mission", "write_figures"]

# (the design study and the mission schedule are design_propeller and schedule_mission:
# propsched.design and propsched.schedule are subpackages)


def __getattr__(name: str):
    if name in __all__:
        return getattr(importlib.import_module("propsched.api"), name)
    raise AttributeError(f"module 'propsched' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
