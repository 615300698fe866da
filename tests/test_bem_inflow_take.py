"""The residual of a subset of cases gathered from the residual of every case
(``ElementResidual.take_cases``, the trim's steps on the cases still iterating) holds the
set-up a residual built for those cases holds, value for value, and gives the same
residuals, inflow solutions and loads bit for bit, under each physics setting (Mach and Re
corrections on or off), for subsets that are small problems and large ones."""

import dataclasses

import numpy as np
import pytest

from propsched.analysis import clear_prepared, prepared_rotor
from propsched.bem import LossModel, Operating, inflow
from propsched.bem.cases import Cases
from propsched.config import RunConfig, use
from propsched.geometry import load_propeller

CONFIGS = [RunConfig(), RunConfig(compressibility="prandtl-glauert"),
           RunConfig(compressibility="off"), RunConfig(reynolds="station"),
           RunConfig(compressibility="off", reynolds="station")]


def _equal(a, b, name):
    """``a`` and ``b`` equal: arrays element for element (NaN where NaN), dataclasses,
    tuples and lists member by member."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        assert np.shape(a) == np.shape(b), name
        np.testing.assert_array_equal(a, b, err_msg=name)
    elif dataclasses.is_dataclass(a) and not isinstance(a, type):
        assert type(a) is type(b), name
        for f in dataclasses.fields(a):
            _equal(getattr(a, f.name), getattr(b, f.name), f"{name}.{f.name}")
    elif isinstance(a, (tuple, list)):
        assert len(a) == len(b), name
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _equal(x, y, f"{name}[{i}]")
    elif not callable(a):
        assert a == b, name


def _cases(n=24, seed=7):
    rng = np.random.default_rng(seed)
    prop = load_propeller(None)
    rotor = prepared_rotor(prop).rotor
    op = Operating.flight(rng.uniform(0.0, 120.0, n), rng.uniform(900.0, 2600.0, n),
                          rng.choice([0.0, 2500.0], n))
    return Cases.build(rotor, op), rng.uniform(-0.3, 0.1, n)


@pytest.mark.parametrize("cfg", CONFIGS, ids=lambda c: f"{c.compressibility}-{c.reynolds}")
@pytest.mark.parametrize("k", [[3], [0, 5, 6, 11, 23], list(range(1, 24, 2))],
                         ids=["one", "small", "large"])
def test_taken_cases_equal_a_residual_built_for_them(cfg, k):
    clear_prepared()
    loss = LossModel()
    with use(cfg):
        cases, pitch = _cases()
        full = inflow.ElementResidual(cases.rotor, cases.op,
                                      cases.rotor.twist + pitch[:, None, None], loss)
        k = np.array(k)
        sub = cases.take(k)
        theta = sub.rotor.twist + (pitch[k] + 0.01)[:, None, None]
        built = inflow.ElementResidual(sub.rotor, sub.op, theta, loss)
        taken = full.take_cases(k, sub.rotor, sub.op, theta)
        assert (taken.size <= inflow.SMALL_PROBLEM) == (k.size < 12)
        for name, value in vars(built).items():
            if name != "_trusted":  # (computed on demand where not kept: compared below)
                _equal(value, getattr(taken, name), name)
        _equal(built.trusted_range(), taken.trusted_range(), "trusted_range")
        rng = np.random.default_rng(1)
        every = np.arange(built.size)
        some = np.sort(rng.choice(built.size, built.size // 3, replace=False))
        for phi, idx in ((rng.uniform(-0.2, 1.5, built.size), every),
                         (rng.uniform(0.0, 1.2, (2, built.size)), every),
                         (rng.uniform(0.0, 1.2, some.size), some)):
            np.testing.assert_array_equal(built(phi, idx), taken(phi, idx))
        solved = [inflow.solve_elements(f, every) for f in (built, taken)]
        _equal(solved[0], solved[1], "solve_elements")
        phi = solved[0][0].reshape(built.shape)
        _equal(built.loads(phi), taken.loads(phi), "loads")
    clear_prepared()
