"""The mission NLP's variables and constraints, declared once as a table of named blocks.

Every block of variables or constraints is one :class:`Block`: a name, one member per step (or
per step and blade section, or per rpm variable, or per coupled pair of steps), its bounds and,
for constraints, the function giving its values and the entries of its Jacobian rows. From
this one table :class:`Layout` generates

* the index of every block in ``x`` and ``g`` (``layout.x["pitch"]``, ``layout.g["thrust"]``),
* the constraint-Jacobian and Lagrangian-Hessian sparsity patterns (CasADi CSC) and the map of
  every declared entry onto its nonzero,
* the value vectors (``g``, Jacobian nonzeros, gradient, Hessian nonzeros) in pattern order,
* the bounds ``lbx, ubx, lbg, ubg``,
* the lookup ``index -> (block, step, section)`` used to name a failing constraint or a bad
  derivative (:meth:`Layout.describe_x`, :meth:`Layout.describe_g`).

Two kinds of derivative are declared. A *section input* is a variable block entering the
per-section CasADi function ``z = (Omega, pitch, alpha)`` (:mod:`propsched.schedule.sections`)
through the map instance -> member and a scale ``d z / d x``; a *section output* constraint is
an output of that function (row member per instance, optionally divided by a per-instance
reference). Their Jacobian entries, the objective gradient and the Hessian follow by the chain
rule from the section function's 3x3 Jacobian and Hessian. A *linear term* is a constant
coefficient between a constraint and a variable member.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

RPM_SCALE = 1000.0  # u = rpm / RPM_SCALE
OMEGA_PER_U = RPM_SCALE * math.pi / 30.0  # d Omega / d u [rad/s]
#: Outputs of the per-section function, in order: residual, element thrust, element power.
RESIDUAL, THRUST, POWER = 0, 1, 2
#: Upper-triangle pairs (a, b) of z = (Omega, pitch, alpha) in the section Hessian's order.
HESS_PAIRS = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))


@dataclass(frozen=True)
class SectionInput:
    """A variable block entering the section function as ``z[slot] = scale * x[member]``."""

    slot: int  # 0: Omega, 1: pitch, 2: alpha
    scale: float
    member_of_inst: np.ndarray  # (M,) block member of every (step, section) instance


@dataclass(frozen=True)
class SectionOutput:
    """A constraint block made of section-function output ``output``: instance i adds
    ``out[output, i] / divisor[i]`` to row member ``row_of_inst[i]`` (divisor None: 1)."""

    output: int
    row_of_inst: np.ndarray
    divisor: Callable[[], np.ndarray] | None = None


@dataclass(frozen=True)
class Linear:
    """Constant Jacobian entries ``coef`` between constraint members ``rows`` and members
    ``cols`` of the variable block ``var``."""

    var: str
    rows: np.ndarray
    cols: np.ndarray
    coef: float


@dataclass(frozen=True)
class Block:
    """A named block of variables or constraints.

    ``step[k]`` is the (0-based) mission step of member k, -1 when the member is not one
    step's (an rpm level, a pair of steps); ``section[k]`` its blade section (None: not per
    section); ``label(k)`` names a member not tied to one step. ``bounds(**inputs)`` gives
    ``(lower, upper)`` (scalars or arrays of the block's size); for constraints ``value(pt)``
    gives the values at an evaluation point, ``section`` / ``linear`` its Jacobian entries.
    """

    name: str
    step: np.ndarray
    bounds: Callable[..., tuple]
    section: np.ndarray | None = None
    label: Callable[[int], str] | None = None
    value: Callable | None = None
    section_input: SectionInput | None = None
    section_output: SectionOutput | None = None
    linear: tuple[Linear, ...] = field(default_factory=tuple)

    @property
    def size(self) -> int:
        return int(self.step.size)


class Entry(NamedTuple):
    """Where an index of ``x`` or ``g`` belongs: block name, member, step and section
    (1-based mission step number; None where the member is not one step's / section's)."""

    block: str
    member: int
    step: int | None
    section: int | None
    label: str

    def __str__(self) -> str:
        return f"{self.block} [{self.label}]"


def index_dtype(n: int) -> type:
    """Integer dtype of indices below ``n``: int32 (half the bytes of numpy's default int64,
    for every per-instance index array and nonzero map of the layout) unless ``n`` needs
    int64. Narrower types are not used: they save nothing that matters (small problems) and
    would overflow in index arithmetic (``cols * nrow + rows``, offsets)."""
    return np.int32 if n < np.iinfo(np.int32).max else np.int64


def indices(n: int, start: int = 0, bound: int | None = None) -> np.ndarray:
    """``start + arange(n)`` in :func:`index_dtype` of ``bound`` (default ``start + n``)."""
    return np.arange(start, start + n, dtype=index_dtype(start + n if bound is None
                                                         else bound))


def _pattern(rows, cols, nrow, ncol):
    """CSC pattern of the (row, col) entries (duplicates merged) and the map entry -> nz
    (:func:`index_dtype`)."""
    import casadi as ca  # imported on use: the CLI starts without loading CasADi

    lin = cols.astype(np.int64) * nrow + rows
    uniq, inverse = np.unique(lin, return_inverse=True)
    del lin
    nnz = uniq.size
    inverse = inverse.astype(index_dtype(nnz))
    colind = np.concatenate(([0], np.cumsum(np.bincount(uniq // nrow, minlength=ncol))))
    # memoryviews: CasADi reads them as fast as Python lists (a numpy array itself goes element
    # by element through numpy scalars, ~10x slower) without a list of ints alive (36 B/entry)
    sp = ca.Sparsity(int(nrow), int(ncol), memoryview(colind.astype(np.int64)),
                     memoryview((uniq % nrow).astype(np.int64)))
    return sp, inverse, nnz


class Layout:
    """Offsets, sparsity patterns, values and lookup generated from the block table."""

    def __init__(self, variables: list[Block], constraints: list[Block], n_steps: int,
                 n_inst: int, step_numbers=None, objective_pairs: tuple = ()):
        self.variables = {b.name: b for b in variables}
        self.constraints = {b.name: b for b in constraints}
        self.n_inst = n_inst
        self.step_numbers = (indices(n_steps, 1) if step_numbers is None
                             else np.asarray(step_numbers))
        self.x = self._offsets(variables)
        self.g = self._offsets(constraints)
        self.nx = sum(b.size for b in variables)
        self.ng = sum(b.size for b in constraints)
        self._inputs = sorted((b for b in variables if b.section_input is not None),
                              key=lambda b: b.section_input.slot)
        # ---- Jacobian: section-output entries (per section input), then linear terms
        rows, cols, self._jac_parts = [], [], []  # the entries; rows, cols dropped once merged
        for con in constraints:
            out = con.section_output
            if out is not None:
                for var in self._inputs:
                    rows.append(self.g[con.name][out.row_of_inst])
                    cols.append(self.x[var.name][var.section_input.member_of_inst])
                    self._jac_parts.append((con, var))
            for lin in con.linear:
                rows.append(self.g[con.name][lin.rows])
                cols.append(self.x[lin.var][lin.cols])
                self._jac_parts.append((con, lin))
        self.jac_sp, self._jac_inv, self._jac_nnz = _pattern(
            np.concatenate(rows), np.concatenate(cols), self.ng, self.nx)
        # the entries' values, sized once: linear coefficients set here, section parts per call
        ends = np.cumsum([r.size for r in rows])
        self._jac_slices = [slice(int(e - r.size), int(e)) for r, e in zip(rows, ends, strict=True)]
        self._jac_entries = np.empty(int(ends[-1]) if ends.size else 0)
        for (_, part), sl in zip(self._jac_parts, self._jac_slices, strict=True):
            if isinstance(part, Linear):
                self._jac_entries[sl] = part.coef
        del rows, cols
        # ---- Hessian (upper triangle): pairs of section inputs of every instance
        col_of = [self.x[v.name][v.section_input.member_of_inst] for v in self._inputs]
        # objective pairs (a powertrain objective's per-step (rpm, shaft power) Hessian):
        # member k of block a with member k of block b, after the section pairs
        self.objective_pairs = tuple(objective_pairs)
        h_rows = np.concatenate([col_of[a] for a, _ in HESS_PAIRS]
                                + [self.x[a] for a, _ in self.objective_pairs])
        h_cols = np.concatenate([col_of[b] for _, b in HESS_PAIRS]
                                + [self.x[b] for _, b in self.objective_pairs])
        del col_of
        if np.any(h_rows > h_cols):
            raise ValueError("section inputs must be declared in z order (upper triangle)")
        self.hess_sp, self._hess_inv, self._hess_nnz = _pattern(h_rows, h_cols, self.nx,
                                                                self.nx)

    def release_derivatives(self) -> None:
        """Drop the Jacobian and Hessian patterns and nonzero maps (what only the solver's
        callbacks use); offsets, pack/unpack, bounds and the lookup stay."""
        self.jac_sp = self.hess_sp = None
        self._jac_inv = self._hess_inv = self._jac_entries = None
        self._jac_parts, self._jac_slices = [], []

    @staticmethod
    def _offsets(blocks) -> dict[str, np.ndarray]:
        total = sum(b.size for b in blocks)
        out, start = {}, 0
        for b in blocks:
            out[b.name] = indices(b.size, start, total)
            start += b.size
        return out

    # ------------------------------------------------------------------ values
    def unpack(self, x) -> dict[str, np.ndarray]:
        """Variable values per block."""
        x = np.asarray(x, dtype=float).ravel()
        return {name: x[idx] for name, idx in self.x.items()}

    def pack(self, values: dict) -> np.ndarray:
        """``x`` from values per block (missing blocks: 0)."""
        x = np.zeros(self.nx)
        for name, v in values.items():
            x[self.x[name]] = v
        return x

    def z(self, values: dict) -> list[np.ndarray]:
        """Section-function inputs ``z[slot]`` (M,) of every instance."""
        return [values[v.name][v.section_input.member_of_inst] * v.section_input.scale
                for v in self._inputs]

    def g_values(self, pt) -> np.ndarray:
        g = np.empty(self.ng)
        for name, con in self.constraints.items():
            g[self.g[name]] = con.value(pt)
        return g

    def jac_values(self, sec_jac) -> np.ndarray:
        """Jacobian nonzeros (order of ``jac_sp``) from the section Jacobian ``sec_jac``
        (9, M): column-major ``d out / d z``, entry ``3 slot + output``."""
        entries = self._jac_entries  # the linear coefficients are already in place
        for (con, part), sl in zip(self._jac_parts, self._jac_slices, strict=True):
            if isinstance(part, Linear):
                continue
            out = con.section_output
            d = np.multiply(sec_jac[3 * part.section_input.slot + out.output],
                            part.section_input.scale, out=entries[sl])
            if out.divisor is not None:
                d *= 1.0 / out.divisor()
        return np.bincount(self._jac_inv, weights=entries, minlength=self._jac_nnz)

    def section_gradient(self, sec_jac, weight) -> np.ndarray:
        """Gradient of ``sum_i weight[i] out[POWER, i]`` over ``x`` (section inputs only)."""
        grad = np.zeros(self.nx)
        for v in self._inputs:
            s = v.section_input
            grad[self.x[v.name]] = np.bincount(
                s.member_of_inst, weights=sec_jac[3 * s.slot + POWER] * weight * s.scale,
                minlength=v.size)
        return grad

    def output_weights(self, lam_g, lam_f_weight) -> list[np.ndarray]:
        """Per-instance weights of the three section outputs in the Lagrangian: the
        multipliers of their constraint rows (divided by the divisors) and, for the power,
        ``lam_f_weight`` (the objective)."""
        w = [None, None, lam_f_weight]
        for name, con in self.constraints.items():
            out = con.section_output
            if out is not None:
                lam = lam_g[self.g[name]][out.row_of_inst]
                w[out.output] = lam if out.divisor is None else lam / out.divisor()
        return w

    def hess_values(self, sec_hess, objective=()) -> np.ndarray:
        """Hessian nonzeros (order of ``hess_sp``) from the section Hessians (6, M) and the
        entries of the ``objective_pairs`` (one array per pair, in their order)."""
        scale = [v.section_input.scale for v in self._inputs]
        entries = np.concatenate([sec_hess[k] * scale[a] * scale[b]
                                  for k, (a, b) in enumerate(HESS_PAIRS)] + list(objective))
        return np.bincount(self._hess_inv, weights=entries, minlength=self._hess_nnz)

    # ------------------------------------------------------------------ bounds
    @staticmethod
    def _bounds(blocks, offsets, n, inputs) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = np.empty(n), np.empty(n)
        for name, b in blocks.items():
            if b.size:  # an empty block (no coupling rows) may have no limits to read
                lo[offsets[name]], hi[offsets[name]] = b.bounds(**inputs)
        return lo, hi

    def x_bounds(self, **inputs) -> tuple[np.ndarray, np.ndarray]:
        return self._bounds(self.variables, self.x, self.nx, inputs)

    def g_bounds(self, **inputs) -> tuple[np.ndarray, np.ndarray]:
        return self._bounds(self.constraints, self.g, self.ng, inputs)

    # ------------------------------------------------------------------ lookup
    def _describe(self, blocks, offsets, index: int) -> Entry:
        for name, idx in offsets.items():
            if idx.size and idx[0] <= index <= idx[-1]:
                b = blocks[name]
                k = int(index - idx[0])
                step = int(self.step_numbers[b.step[k]]) if b.step[k] >= 0 else None
                sec = int(b.section[k]) if b.section is not None else None
                if b.label is not None:
                    label = b.label(k)
                elif step is None:
                    label = f"member {k}"
                else:
                    label = f"step {step}" + ("" if sec is None else f", section {sec}")
                return Entry(name, k, step, sec, label)
        raise IndexError(f"index {index} outside the layout")

    def describe_x(self, index: int) -> Entry:
        """Block, member, step and section of variable ``index``."""
        return self._describe(self.variables, self.x, int(index))

    def describe_g(self, index: int) -> Entry:
        """Block, member, step and section of constraint ``index``."""
        return self._describe(self.constraints, self.g, int(index))

    def worst_violation(self, g, lbg, ubg) -> tuple[Entry, float] | None:
        """The constraint farthest outside its bounds (non-finite first), or None."""
        g = np.asarray(g, dtype=float)
        viol = np.maximum(lbg - g, g - ubg)
        viol = np.where(np.isfinite(g), np.maximum(viol, 0.0), np.inf)
        if viol.size == 0 or not np.any(viol > 0):
            return None
        k = int(np.argmax(viol))
        return self.describe_g(k), float(viol[k])
