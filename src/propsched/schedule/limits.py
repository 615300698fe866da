"""Operating limits of a mission schedule (:class:`Limits`): rpm range, blade-angle range at
75 % radius, helical tip Mach and the optional rate limits between consecutive steps;
:func:`limits_for` makes them from a propeller's operating block and the options given
(:func:`propsched.envelope.resolve`, the rule of the CLI and the API)."""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

from propsched.envelope import BUILT_IN, Envelope, provenance_text, resolve
from propsched.errors import UserError

#: the parameters of :class:`Limits` an error may name (the CLI maps them to its options)
LIMIT_PARAMETERS = ("rpm_min", "rpm_max", "beta75_min_rad", "beta75_max_rad", "tip_mach_max",
                    "max_rpm_step", "max_pitch_step_rad")


@dataclass(frozen=True)
class Limits:
    """Operating limits of the schedule (SI; rpm in rpm).

    The blade-angle limits bound beta_75 = twist(0.75 R) + collective offset (the schedule
    CSV's ``beta75_deg``), so they mean the same for every propeller; the defaults span fine
    pitch to near feather and are not meant to be active.
    """

    rpm_min: float = BUILT_IN.rpm_range[0]
    rpm_max: float = BUILT_IN.rpm_range[1]
    beta75_min_rad: float = BUILT_IN.beta75_range_rad[0]
    beta75_max_rad: float = BUILT_IN.beta75_range_rad[1]
    tip_mach_max: float = BUILT_IN.tip_mach_max
    max_rpm_step: float | None = None
    max_pitch_step_rad: float | None = None
    #: where each limit came from, ``(name, origin)`` pairs (:func:`limits_for`); empty when
    #: the limits were built directly
    source: tuple[tuple[str, str], ...] = ()

    def __post_init__(self):
        """Reject impossible limits with one line naming the parameter (the CLI restates it
        with its option names: ``commands.flags.FLAGS``)."""
        for name in LIMIT_PARAMETERS:
            value = getattr(self, name)
            if value is None and name in ("max_rpm_step", "max_pitch_step_rad"):
                continue  # the rate limits are optional
            if not (isinstance(value, numbers.Real)
                                          and not isinstance(value, bool)
                                          and math.isfinite(value)):
                raise UserError(f"{name} must be a finite number, got {value!r}",
                                parameters=(name,), value=value)
        checks = [
            (self.rpm_min > 0, "rpm_min must be positive", ("rpm_min",)),
            (self.rpm_max > self.rpm_min, "rpm_max must exceed rpm_min", ("rpm_max", "rpm_min")),
            (self.beta75_max_rad > self.beta75_min_rad, "beta75_max_rad must exceed "
             "beta75_min_rad", ("beta75_max_rad", "beta75_min_rad")),
            (abs(self.beta75_min_rad) < math.radians(89)
             and abs(self.beta75_max_rad) < math.radians(89),
             "beta75_min_rad and beta75_max_rad (blade angle at 75 % radius) must lie within "
             "+-89 deg", ("beta75_min_rad", "beta75_max_rad")),
            (0.1 < self.tip_mach_max <= 1.5, "tip_mach_max must lie in (0.1, 1.5]",
             ("tip_mach_max",)),
            (self.max_rpm_step is None or self.max_rpm_step > 0,
             "max_rpm_step must be positive", ("max_rpm_step",)),
            (self.max_pitch_step_rad is None or self.max_pitch_step_rad > 0,
             "max_pitch_step_rad must be positive", ("max_pitch_step_rad",)),
        ]
        for ok, text, names in checks:
            if not ok:
                raise UserError(text, parameters=names, value=getattr(self, names[0]))

    @property
    def coupled(self) -> bool:
        return self.max_rpm_step is not None or self.max_pitch_step_rad is not None

    def pitch_offset_bounds(self, twist75_rad: float) -> tuple[float, float]:
        """Bounds of the collective offset [rad] for a blade with twist ``twist75_rad`` at 75 %."""
        return self.beta75_min_rad - twist75_rad, self.beta75_max_rad - twist75_rad


def limits_for(envelope: Envelope | None, *, rpm_min: float | None = None,
               rpm_max: float | None = None, beta75_min_rad: float | None = None,
               beta75_max_rad: float | None = None, tip_mach_max: float | None = None,
               max_rpm_step: float | None = None,
               max_pitch_step_rad: float | None = None) -> Limits:
    """The schedule's limits: each given value (not None), else the propeller's operating
    block ``envelope``, else the built-in default (:func:`propsched.envelope.resolve`), with
    where each came from in ``source``; the rate limits are options only (default none)."""
    r = resolve(envelope, rpm_min=rpm_min, rpm_max=rpm_max, beta75_min_rad=beta75_min_rad,
                beta75_max_rad=beta75_max_rad, tip_mach_max=tip_mach_max)
    names = ("rpm_min", "rpm_max", "beta75_min", "beta75_max", "tip_mach_max")
    return Limits(rpm_min=r.rpm_min, rpm_max=r.rpm_max, beta75_min_rad=r.beta75_min_rad,
                  beta75_max_rad=r.beta75_max_rad, tip_mach_max=r.tip_mach_max,
                  max_rpm_step=max_rpm_step, max_pitch_step_rad=max_pitch_step_rad,
                  source=tuple((n, r.source[n]) for n in names))


def provenance_line(limits: Limits) -> str:
    """``limits: rpm 800-1250 [propeller file], beta75 0-75 deg [...], tip Mach 0.8 [...]``:
    the limits and where each came from (``given`` when built directly), for the headline."""
    return "limits: " + provenance_text(limits, dict(limits.source),
                                        ("rpm", "beta75", "tip_mach_max"))
