"""The powertrain consumption as a CasADi function with exact first and second derivatives, for
the mission NLP's objective (:mod:`propsched.schedule.nlp`): the same
:meth:`~propsched.powertrain.models.Powertrain.consumption` the numpy evaluation calls, on
symbols."""

from __future__ import annotations

import numpy as np


def consumption_derivatives(powertrain, n_points: int):
    """A CasADi function of ``(omega (1, n), power (1, n), cond (k, n))`` giving per point the
    consumption ``F`` and ``dF/domega, dF/dP, d2F/domega2, d2F/domega dP, d2F/dP2`` (6, n)
    (rad/s, W; F in W of battery power or kg/s of fuel)."""
    import casadi as ca

    k = powertrain.conditions(np.zeros(1), np.zeros(1)).shape[1]
    omega, power = ca.MX.sym("omega"), ca.MX.sym("power")
    cond = ca.MX.sym("cond", k)
    f = powertrain.consumption(omega, power, [cond[j] for j in range(k)])
    z = ca.vertcat(omega, power)
    hess, grad = ca.hessian(f, z)
    out = ca.vertcat(f, grad[0], grad[1], hess[0, 0], hess[0, 1], hess[1, 1])
    one = ca.Function("consumption", [omega, power, cond], [out])
    return one.map(n_points)


def evaluate_derivatives(fun, omega, power, cond) -> np.ndarray:
    """``fun`` (:func:`consumption_derivatives`) at numpy arrays: (6, n)."""
    return np.asarray(fun(np.asarray(omega, float)[None, :], np.asarray(power, float)[None, :],
                          np.asarray(cond, float).T.reshape(-1, np.size(omega))))
