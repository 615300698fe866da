"""Random feasible missions against the brute-force reference (does the NLP reach the exhaustive
1-rpm minimum of every step? :mod:`propsched.schedule.verify`; ``scripts/random_missions.py``
for the full 200-mission run).

* default suite: 3 small random missions (one also with random no-go bands) are all solved and
  every step's power is within 0.1 % of the brute force (rpm in 1-rpm steps over the allowed
  range, pitch trimmed by the numpy BEM);
* the generator is seeded, stays inside the envelope, and its phases map to 3-speed levels;
* a mission the propeller cannot fly is reported as a failure with its message, not hidden;
* slow: 20 random missions (every 4th also with bands), same acceptance.
"""

import numpy as np
import pytest

from propsched.schedule.limits import Limits
from propsched.schedule.mission import LEVELS
from propsched.schedule.verify import (
    Envelope,
    MissionJob,
    check_mission,
    random_missions,
    summarise,
)

#: expected figures and constructed cases of these tests were derived with the former polar
#: physics (tests/conftest.py); under the default ones (issue 22) they need regenerating
pytestmark = pytest.mark.usefixtures("former_polars")

LIMITS = Limits()


def _run(n, seed, env, band_every):
    missions = random_missions(n, seed, None, LIMITS, env)
    jobs = [MissionJob.of(m, None, LIMITS, band_seed=seed * 1000 + j
                          if band_every and j % band_every == 0 else None)
            for j, m in enumerate(missions)]
    return missions, summarise([check_mission(job) for job in jobs])


def _accept(s):
    assert s["failures"] == []
    assert s["runs_solved"] == s["runs"]
    assert s["steps_beyond_tolerance"] == []
    assert s["max_rel_error"] < 1e-3
    # the schedule cannot beat the exhaustive 1-rpm grid by more than the sub-rpm optimum
    assert s["min_rel_error"] > -1e-5


def test_three_small_random_missions_match_the_brute_force():
    missions, s = _run(3, 7, Envelope(steps=(3, 5)), band_every=3)
    assert s["missions"] == 3 and s["banded_runs"] == 1 and s["runs"] == 4
    assert s["steps_compared"] == sum(m.n_steps for m in missions) + missions[0].n_steps
    _accept(s)


def test_random_missions_are_seeded_and_inside_the_envelope():
    env = Envelope(steps=(5, 30))
    a = random_missions(6, 3, None, LIMITS, env)
    b = random_missions(6, 3, None, LIMITS, env)
    for ma, mb in zip(a, b, strict=True):
        assert np.array_equal(ma.thrust_N, mb.thrust_N) and np.array_equal(ma.phase, mb.phase)
    for m in a:
        assert env.steps[0] <= m.n_steps <= env.steps[1]
        assert np.all((m.altitude_m >= 0) & (m.altitude_m <= 6000))
        assert np.all((m.velocity_mps >= 40) & (m.velocity_mps <= 130))
        assert np.all((m.thrust_N >= 300) & (m.thrust_N <= 12000))
        assert set(m.rpm_level) <= set(LEVELS)
    assert len({str(list(m.phase)) for m in a}) > 1


def test_an_infeasible_mission_is_reported_as_a_failure():
    from propsched.schedule.mission import mission_from_arrays

    m = mission_from_arrays([0.0, 1000.0], [60.0, 80.0], [5000.0, 90000.0],
                            phase=["climb", "climb"], name="too_much_thrust")
    res = check_mission(MissionJob.of(m, None, LIMITS))
    s = summarise([res])
    assert s["runs_solved"] == 0
    assert any("step 2" in f and "max reachable" in f for f in s["failures"])
    assert any("brute force finds no admissible rpm at step(s) [2]" in f for f in s["failures"])


@pytest.mark.slow
def test_twenty_random_missions_match_the_brute_force():
    _, s = _run(20, 11, Envelope(steps=(5, 15)), band_every=4)
    assert s["runs"] == 25
    _accept(s)
