"""Library errors name the library's parameters, the commands layer restates them with its
flags: Limits names the limit that is wrong (it said "--rpm-min must be positive" for an
infinite tip-Mach limit), and UserError.renamed replaces whole parameter names only."""

import math

import pytest

from propsched.commands.schedule import LIMIT_OPTIONS
from propsched.errors import UserError
from propsched.schedule.limits import Limits


@pytest.mark.parametrize(("kw", "parameter", "text"), [
    ({"tip_mach_max": math.inf}, "tip_mach_max", "tip_mach_max must be a finite number"),
    ({"rpm_max": math.nan}, "rpm_max", "rpm_max must be a finite number"),
    ({"rpm_min": -5.0}, "rpm_min", "rpm_min must be positive"),
    ({"rpm_min": 3500.0}, "rpm_max", "rpm_max must exceed rpm_min"),
    ({"beta75_min_rad": 0.9, "beta75_max_rad": 0.5}, "beta75_max_rad",
     "beta75_max_rad must exceed beta75_min_rad"),
    ({"max_pitch_step_rad": 0.0}, "max_pitch_step_rad", "max_pitch_step_rad must be positive"),
])
def test_limits_errors_name_the_parameter(kw, parameter, text):
    with pytest.raises(UserError) as info:
        Limits(**kw)
    assert str(info.value).startswith(text) and parameter in info.value.parameters
    assert "--" not in str(info.value)  # no CLI vocabulary in the library


def test_the_cli_restates_limits_errors_with_its_options():
    with pytest.raises(UserError) as info:
        Limits(beta75_min_rad=0.9, beta75_max_rad=0.5)
    assert str(info.value.renamed(LIMIT_OPTIONS)) == \
        "--beta75-max-deg must exceed --beta75-min-deg"
    assert set(LIMIT_OPTIONS) == {"rpm_min", "rpm_max", "beta75_min_rad", "beta75_max_rad",
                                  "tip_mach_max", "max_rpm_step", "max_pitch_step_rad"}


def test_renamed_replaces_whole_parameter_names_only():
    exc = UserError("rpm_min must be below rpm_min_hint and rpm_max", parameters=("rpm_min",))
    assert str(exc.renamed({"rpm_min": "--rpm-min", "rpm_max": "--rpm-max"})) == \
        "--rpm-min must be below rpm_min_hint and rpm_max"  # rpm_max is not a listed parameter
    assert UserError("plain").renamed({"x": "--x"}).parameters == ()
