"""No-go rpm bands as exact disjunctions, solved by branch enumeration around the mission NLP.

Every step's operating rpm must lie outside every band (paper section 6.2: the blade must not
dwell at a resonance; transits between steps are allowed). "rpm outside [lo, hi]" is the
disjunction ``rpm <= lo  OR  rpm >= hi``; each side is a bound on the rpm variable, so a branch
is just a re-solve of the same NLP with changed bounds.

* **Relaxation**: solve without bands. Its energy is a lower bound of every branch.
* **Uncoupled** (no ``--max-rpm-step``/``--max-pitch-step``): the objective is a sum over rpm
  variables of independent terms (a step in ``multi``, a level in ``three``), so every variable
  is its own branch-and-bound tree. All trees advance together: each round solves ONE NLP in
  which every variable that still has an open node gets that node's bounds; per variable the
  node is pruned if infeasible or not better than the variable's incumbent, branched again if
  its rpm falls inside another band, or becomes the incumbent. The trees are enumerated
  exhaustively (both sides of every band met), so the result is the best allowed side per
  variable, not the paper's "nearest allowed rpm" rule.
* **Coupled**: the steps interact through the rate limits, so one joint tree is searched depth
  first (nearer side first), pruning nodes whose NLP energy (a lower bound of their subtree) is
  not below the incumbent.

A final solve with every variable's chosen interval returns one consistent NLP solution (none
when no relaxed rpm lies inside a band: the relaxed solution is then the answer).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from propsched.envelope import FILE, resolve
from propsched.errors import UserError
from propsched.schedule.nlp import NLPSolution
from propsched.schedule.problem import ModeProblem
from propsched.structure.nogo import EDGE_TOL_RPM, NogoBand, load_nogo

#: an rpm within this of a band edge counts as outside (on the edge): NogoBand's tolerance
INSIDE_TOL_RPM = EDGE_TOL_RPM
PRUNE_RTOL = 1e-7
FEAS_TOL = 1e-4  # relative thrust slack above which a branch is infeasible for a step


class Band(NogoBand):
    """A no-go band as the schedule holds it: sorted and merged with the bands it overlaps
    (:func:`bands_from_nogo`); the edge convention and :meth:`contains` are
    :class:`~propsched.structure.nogo.NogoBand`'s (the edges are allowed)."""

    __slots__ = ()


def bands_from_nogo(nogo_bands) -> list[Band]:
    """Sorted, merged :class:`Band` list from ``NogoBand`` objects (overlaps merged; a merged
    band names every cause: ``"flap1 EO8 + edge2 EO16"``)."""
    items = sorted(nogo_bands, key=lambda b: (float(b.rpm_min), float(b.rpm_max)))
    merged: list[list] = []
    for b in items:
        lo, hi = float(b.rpm_min), float(b.rpm_max)
        if merged and lo <= merged[-1][1]:
            merged[-1][1] = max(merged[-1][1], hi)
            merged[-1][2].append(b)
        else:
            merged.append([lo, hi, [b]])
    return [Band(lo, hi, parts[0].mode, parts[0].engine_order, parts[0].crossing_rpm)
            if len(parts) == 1 else Band(lo, hi, " + ".join(p.label for p in parts))
            for lo, hi, parts in merged]


def load_bands(spec: str | None, prop, prop_path=None, rpm_range=(0.0, math.inf)) -> tuple[
        list[Band], str]:
    """Bands for ``--nogo`` ``none`` | ``auto`` | FILE, and a text saying where they came from.

    ``auto`` runs the blade-dynamics analysis of the propeller
    (:func:`propsched.structure.campbell.nogo_bands`, bands intersecting the rpm limits) with
    the engine orders and frequency margin of the propeller's operating block
    (``campbell_orders``, ``campbell_margin``: a designed propeller carries its requirements'),
    else 1, 2, 3, 4, B, 2B within +-2 % (:func:`propsched.envelope.resolve`); the text says
    which came from the propeller file.
    """
    if spec is None or spec.lower() == "none":
        return [], "none"
    if spec.lower() == "auto":
        # imported here: the blade dynamics (scipy.interpolate, .optimize) cost ~0.3-0.9 s of
        # start-up that --nogo none / FILE runs do not need
        from propsched.geometry import load_propeller
        from propsched.structure.campbell import nogo_bands

        if prop is None:  # None, None: the bundled propeller
            prop = load_propeller(prop_path)
        envelope = getattr(prop, "operating", None)
        lim = resolve(envelope)
        try:
            raw = nogo_bands(prop, rpm_max=max(rpm_range[1], 100.0)
                             if math.isfinite(rpm_range[1]) else 3000.0,
                             orders=lim.campbell_orders, margin=lim.campbell_margin,
                             operating_range=rpm_range)
        except UserError as exc:
            raise UserError(f"bands auto: {exc}; or give bands FILE (a nogo.json) or "
                            "bands none", parameters=("bands",)) from None
        from_file = [n for n, k in (("orders", "campbell_orders"), ("margin", "campbell_margin"))
                     if lim.source[k] == FILE]
        origin = "" if not from_file else (
            f"; {' and '.join(from_file)} from the propeller file"
            + (f" ({envelope.source})" if envelope.source else ""))
        return bands_from_nogo(raw), ("auto (blade dynamics of the propeller, EO "
                                      f"{lim.campbell_orders}, margin "
                                      f"{100 * lim.campbell_margin:g} %{origin})")
    return bands_from_nogo(load_nogo(spec)), str(spec)


def band_index(rpm, bands: list[Band]) -> np.ndarray:
    """Index of the band containing each rpm (-1: outside every band)."""
    rpm = np.atleast_1d(np.asarray(rpm, dtype=float))
    out = np.full(rpm.shape, -1, dtype=int)
    for b, band in enumerate(bands):
        out = np.where((out < 0) & band.contains(rpm), b, out)
    return out


@dataclass
class _Node:
    lb: np.ndarray  # rpm bounds of all variables (coupled) or of one variable (uncoupled)
    ub: np.ndarray
    bound: float  # energy of the parent's solution (lower bound)
    depth: int = 0


@dataclass
class BranchResult:
    """Outcome of the band enumeration of one mode."""

    solution: NLPSolution  # final consistent solution, every rpm outside every band
    relaxed: NLPSolution
    rpm_lb: np.ndarray
    rpm_ub: np.ndarray
    side: list[str]  # per rpm variable: free | below | above
    band_of_var: np.ndarray  # per variable: band containing its relaxed rpm (-1 none)
    band_cost_J: list[float]  # per band: energy cost (constrained - relaxed), attributed
    nodes: int
    nlp_solves: int
    strategy: str
    log: list[dict] = field(default_factory=list)


def _feasible_vars(problem: ModeProblem, sol: NLPSolution) -> np.ndarray:
    bad = np.zeros(problem.n_var, dtype=bool)
    steps = sol.infeasible_steps(FEAS_TOL)
    bad[np.unique(problem.var_of_step[steps])] = True
    return ~bad & np.isfinite(sol.energy_var)


def _children(lb, ub, k, band: Band):
    """Below/above children of variable k (arrays copied), empty intervals dropped."""
    out = []
    if band.rpm_min >= lb[k] - 1e-9:
        lo, hi = lb.copy(), ub.copy()
        hi[k] = min(hi[k], band.rpm_min)
        out.append(("below", lo, hi))
    if band.rpm_max <= ub[k] + 1e-9:
        lo, hi = lb.copy(), ub.copy()
        lo[k] = max(lo[k], band.rpm_max)
        out.append(("above", lo, hi))
    return out


def enumerate_bands(problem: ModeProblem, relaxed: NLPSolution, bands: list[Band], *,
                    progress: bool = True, label: str = "") -> BranchResult:
    """Exact band enumeration for one mode, starting from the relaxed solution."""
    if problem.limits.coupled:
        return _branch_and_bound(problem, relaxed, bands, progress=progress, label=label)
    return _independent_trees(problem, relaxed, bands, progress=progress, label=label)


def _finish(problem, relaxed, bands, lb, ub, best_sol, nodes, solves0, strategy, log,
            label) -> BranchResult:
    """One consistent solution with every variable in its chosen interval: a final solve,
    unless no variable was moved off the relaxation's bounds (no relaxed rpm inside a band):
    the relaxed solution is then feasible for the band-constrained problem and, being optimal
    for the relaxation of it, optimal for it too — the same NLP with the same bounds, which a
    re-solve would only repeat."""
    if np.array_equal(lb, problem.rpm_lb0) and np.array_equal(ub, problem.rpm_ub0):
        sol = relaxed
    else:
        sol = problem.solve(lb, ub, warm=best_sol, label=f"{label} final")
    band_of_var = band_index(relaxed.rpm_var, bands)
    side = []
    for k in range(problem.n_var):
        b = band_of_var[k]
        if b < 0:
            side.append("free")
        else:
            side.append("below" if sol.rpm_var[k] <= bands[b].rpm_min + 0.01 else "above")
    cost = [float(np.sum((sol.energy_var - relaxed.energy_var)[band_of_var == b]))
            for b in range(len(bands))]
    return BranchResult(solution=sol, relaxed=relaxed, rpm_lb=lb, rpm_ub=ub, side=side,
                        band_of_var=band_of_var, band_cost_J=cost, nodes=nodes,
                        nlp_solves=problem.n_solves - solves0, strategy=strategy, log=log)


def _independent_trees(problem, relaxed, bands, *, progress, label) -> BranchResult:
    from tqdm import tqdm

    n = problem.n_var
    lb0, ub0 = problem.rpm_lb0.copy(), problem.rpm_ub0.copy()
    solves0 = problem.n_solves
    inc_energy = np.full(n, math.inf)
    inc_lb, inc_ub = lb0.copy(), ub0.copy()
    open_nodes: list[list[_Node]] = [[] for _ in range(n)]
    feas = _feasible_vars(problem, relaxed)
    in_band = band_index(relaxed.rpm_var, bands)
    for k in range(n):
        if in_band[k] < 0 or not feas[k]:
            inc_energy[k] = relaxed.energy_var[k]
            continue
        for _, lo, hi in _children(lb0, ub0, k, bands[in_band[k]]):
            open_nodes[k].append(_Node(lo[k:k + 1], hi[k:k + 1], relaxed.energy_var[k], 1))
    total = sum(len(q) for q in open_nodes)
    bar = tqdm(total=total, desc=f"no-go branches {label}".strip(), unit="node",
               disable=not progress or total == 0, leave=False)
    nodes = 0
    log = []
    best_sol = relaxed
    while any(open_nodes):
        lb, ub = inc_lb.copy(), inc_ub.copy()
        active = {}
        for k in range(n):
            if open_nodes[k]:
                node = open_nodes[k].pop(0)
                active[k] = node
                lb[k], ub[k] = node.lb[0], node.ub[0]
        sol = problem.solve(lb, ub, warm=best_sol, label=f"{label} round {len(log) + 1}")
        feas = _feasible_vars(problem, sol)
        where = band_index(sol.rpm_var, bands)
        entry = {"round": len(log) + 1, "variables": len(active), "status": sol.status,
                 "iterations": sol.iterations, "wall_s": round(sol.wall_s, 3)}
        for k, node in active.items():
            nodes += 1
            e = sol.energy_var[k]
            if not feas[k] or e >= inc_energy[k] * (1.0 - PRUNE_RTOL):
                continue  # infeasible side, or no better than the incumbent: prune
            if where[k] >= 0:  # landed in another band: branch again inside this node
                kids = _children(np.array([lb[k]]), np.array([ub[k]]), 0, bands[where[k]])
                for _, lo, hi in kids:
                    open_nodes[k].append(_Node(lo, hi, e, node.depth + 1))
                bar.total += len(kids)
                continue
            inc_energy[k] = e
            inc_lb[k], inc_ub[k] = lb[k], ub[k]
        bar.update(len(active))
        log.append(entry)
        best_sol = sol
    bar.close()
    lost = np.flatnonzero(~np.isfinite(inc_energy))
    if lost.size:
        k = lost[0]
        steps = problem.mission.step[problem.var_of_step == k]
        raise UserError(f"{problem.var_names[k]} (steps {steps[0]}..{steps[-1]}): no allowed "
                        "rpm outside the no-go bands reaches the required thrust within the "
                        "limits; relax the limits or the bands")
    return _finish(problem, relaxed, bands, inc_lb, inc_ub, best_sol, nodes, solves0,
                   "independent trees (uncoupled steps)", log, label)


def _branch_and_bound(problem, relaxed, bands, *, progress, label) -> BranchResult:
    from tqdm import tqdm

    lb0, ub0 = problem.rpm_lb0.copy(), problem.rpm_ub0.copy()
    solves0 = problem.n_solves
    best = math.inf
    best_lb = best_ub = None
    best_sol = None
    stack = [(_Node(lb0, ub0, relaxed.energy, 0), relaxed)]
    nodes = 0
    log = []
    bar = tqdm(desc=f"no-go branch and bound {label}".strip(), unit="node",
               disable=not progress, leave=False)
    first = True
    while stack:
        node, parent = stack.pop()
        if node.bound >= best * (1.0 - PRUNE_RTOL):
            continue
        if first:
            sol, first = relaxed, False
        else:
            sol = problem.solve(node.lb, node.ub, warm=parent, label=f"{label} node {nodes}",
                                infeasible_ok=True)
            nodes += 1
            bar.update(1)
        infeasible = not sol.success or sol.infeasible_steps(FEAS_TOL).size > 0
        log.append({"node": nodes, "depth": node.depth, "status": sol.status,
                    "energy_J": None if infeasible else round(sol.energy, 1)})
        if infeasible or sol.energy >= best * (1.0 - PRUNE_RTOL):
            continue
        where = band_index(sol.rpm_var, bands)
        inside = np.flatnonzero(where >= 0)
        if inside.size == 0:
            best, best_lb, best_ub, best_sol = sol.energy, node.lb, node.ub, sol
            continue
        # branch on the variable deepest inside its band
        depth_in = [min(sol.rpm_var[k] - bands[where[k]].rpm_min,
                        bands[where[k]].rpm_max - sol.rpm_var[k]) for k in inside]
        k = inside[int(np.argmax(depth_in))]
        band = bands[where[k]]
        kids = _children(node.lb, node.ub, k, band)
        nearer = "below" if sol.rpm_var[k] - band.rpm_min < band.rpm_max - sol.rpm_var[k] \
            else "above"
        kids.sort(key=lambda c: c[0] == nearer)  # nearer side last = popped first (DFS)
        for _, lo, hi in kids:
            stack.append((_Node(lo, hi, sol.energy, node.depth + 1), sol))
    bar.close()
    if best_sol is None:
        raise UserError("no schedule with every step outside the no-go bands reaches the "
                        "required thrust within the limits and rate limits; relax them")
    return _finish(problem, relaxed, bands, best_lb, best_ub, best_sol, nodes, solves0,
                   "branch and bound (coupled steps)", log, label)


def nearest_edge_rule(problem: ModeProblem, relaxed: NLPSolution, bands: list[Band],
                      label: str = "") -> NLPSolution | None:
    """The paper's rule for comparison: every rpm variable inside a band is fixed at the
    nearest band edge within the rpm limits (the other edge when the nearer one lies beyond a
    limit, e.g. above the tip-Mach rpm) and the pitch re-optimised (None when no variable is
    inside a band, when neither edge is within the limits, or when that fixed-rpm problem
    cannot be solved)."""
    where = band_index(relaxed.rpm_var, bands)
    if not np.any(where >= 0):
        return None
    lb, ub = problem.rpm_lb0.copy(), problem.rpm_ub0.copy()
    for k in np.flatnonzero(where >= 0):
        b = bands[where[k]]
        r = relaxed.rpm_var[k]
        order = (b.rpm_min, b.rpm_max) if r - b.rpm_min <= b.rpm_max - r else (b.rpm_max,
                                                                              b.rpm_min)
        inside = [e for e in order if lb[k] - 1e-9 <= e <= ub[k] + 1e-9]
        if not inside:
            return None
        edge = float(np.clip(inside[0], lb[k], ub[k]))
        lb[k] = ub[k] = edge
    sol = problem.solve(lb, ub, warm=relaxed, label=f"{label} nearest-edge rule",
                        must_succeed=False, infeasible_ok=True)
    return sol if sol.success else None
