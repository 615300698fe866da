"""Mission scheduling (paper section 6): the minimum-energy rpm and pitch schedule of a mission
as one CasADi/Ipopt NLP per mode (multi-rotational-speed and the conventional 3-speed
baseline), no-go rpm bands by exact branch enumeration, CSV/JSON/figure output.

Modules: :mod:`.mission` (CSV format), :mod:`.casadi_polars` (smooth polars), :mod:`.nlp`
(the NLP) over :mod:`.layout` (its block table), :mod:`.sections` (per-section CasADi
functions), :mod:`.callbacks` (Ipopt callbacks), :mod:`.derivative_check`; :mod:`.problem`
(one mode: bounds, starts, retries), :mod:`.branch` (no-go bands), :mod:`.export` (exact-BEM
tables, files), :mod:`.plots`, :mod:`.run` (the schedule's named stages), :mod:`.result` (the
result and its files). The entry point is :func:`propsched.schedule_mission`.
"""

from propsched.schedule.limits import Limits
from propsched.schedule.mission import Mission, load_mission, mission_from_arrays
from propsched.schedule.result import ScheduleResult

__all__ = ["Limits", "Mission", "ScheduleResult", "load_mission", "mission_from_arrays"]
