"""The operating envelope a designed propeller carries into ``campbell`` and ``schedule``: the
``operating`` block of design.json (:class:`propsched.envelope.Envelope`), read off the
requirements TOML the design was made for. An ``[operating]`` table in the TOML gives any of
``rpm``, ``beta75_deg`` and ``campbell_rpm`` explicitly (the aircraft's envelope where the
design points and the mission do not cover all of its flight, e.g. a descent); what it
leaves out is derived:

* ``rpm``: from the lowest to the highest rpm bound of every ``[[point]]`` and the
  ``[mission]`` (the speeds the aircraft lets the propeller turn anywhere in its flight);
* ``beta75_deg``: likewise over the blade-angle bounds of the off-design points and the
  mission (the design point's blade angle is the MIL design's own, not a limit); absent
  when none of them is flown at a free blade angle;
* ``tip_mach_max``: ``[constraints] tip_mach``;
* ``campbell_rpm``: the ``[structure] keep_clear_rpm`` range when given (where the design
  kept no-go bands away), else the rpm range;
* ``campbell_margin`` and ``campbell_orders``: the ``[structure] margin`` and ``orders`` the
  design's structural checks used (their defaults, 2 % and 1,2,3,4,B,2B, when the file
  gives none), so the no-go bands of the designed propeller are the requirements'.

The union is the envelope, not a per-phase schedule: a file that allows 800-1250 rpm at
takeoff and 800-1000 rpm in cruise gives 800-1250 rpm.
"""

from __future__ import annotations

from propsched.design.requirements import Requirements
from propsched.envelope import Envelope


def envelope_from_requirements(req: Requirements) -> Envelope:
    """The operating block of a propeller designed for ``req`` (see the module docstring)."""
    rpm_bounds = [p.rpm_bounds for p in req.points]
    beta_bounds = [p.beta75_bounds for p in req.off_design]
    if req.mission is not None:
        rpm_bounds.append(req.mission.rpm_bounds)
        beta_bounds.append(req.mission.beta75_bounds)
    rpm = (min(b[0] for b in rpm_bounds), max(b[1] for b in rpm_bounds))
    beta = (min(b[0] for b in beta_bounds), max(b[1] for b in beta_bounds)) if beta_bounds \
        else None
    given = req.operating or Envelope()
    rpm = given.rpm_range or (float(rpm[0]), float(rpm[1]))
    keep_clear = req.structure.keep_clear_rpm if req.structure is not None else None
    return Envelope(rpm_range=rpm, tip_mach_max=float(req.tip_mach),
                    beta75_range_rad=given.beta75_range_rad or beta,
                    campbell_rpm_range=given.campbell_rpm_range or tuple(
                        map(float, keep_clear or rpm)),
                    campbell_margin=float(req.blade.margin),
                    campbell_orders=req.blade.orders, source=req.source)
