"""Vectorised 1-D numerics shared by the BEM and the schedule polish: a bracket scan, the
Illinois variant of regula falsi for roots and Brent's method for minima.

All three work on ``n`` independent problems held as flat arrays and evaluate the function
only on the problems still iterating: ``f(x, idx)`` receives trial points ``x`` for the
problems ``idx`` (an index array into the ``n``) and returns their values. Converged problems
drop out, so the cost follows the median problem, not the slowest one.

Every root problem keeps a sign-changing bracket, so convergence is guaranteed (Ning 2014's
argument for the BEM residual).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

_GOLD = 0.5 * (3.0 - math.sqrt(5.0))


def first_bracket(f, lo, hi, n_scan: int, idx=None, at_once: bool = False):
    """The first sign-changing interval of ``f`` on ``n_scan`` equally spaced points from ``lo``
    to ``hi`` (flat arrays over the problems ``idx``; default all).

    Points are evaluated one at a time and a problem stops at its first sign change, giving
    exactly the interval a full scan would. ``at_once``: every point in one call of ``f``
    (``x`` of shape (n_scan, n)), the same interval from the full scan: cheaper for a few
    problems, where the cost of a call does not grow with its size. Returns
    ``(a, b, fa, fb, found)``."""
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    n = lo.size
    idx = np.arange(n) if idx is None else np.asarray(idx)
    step = 1.0 / (n_scan - 1)
    if at_once:
        return _first_bracket_at_once(f, lo, hi, n_scan, idx, step)
    a, b = lo.copy(), lo.copy()
    fa = f(lo, idx)
    fb = fa.copy()
    found = np.zeros(n, dtype=bool)
    # the scanning problems' state, compacted as problems find their interval
    act, x_prev, f_prev, lo_a, span, gi = np.arange(n), lo, fa, lo, hi - lo, idx
    for j in range(1, n_scan):
        if act.size == 0:
            break
        xj = lo_a + (j * step) * span
        fj = f(xj, gi)
        hit = np.sign(f_prev) * np.sign(fj) <= 0
        out = act[hit]
        a[out], fa[out], b[out], fb[out] = x_prev[hit], f_prev[hit], xj[hit], fj[hit]
        found[out] = True
        go = ~hit
        act, x_prev, f_prev, lo_a, span, gi = (v[go] for v in (act, xj, fj, lo_a, span, gi))
    return a, b, fa, fb, found


def _first_bracket_at_once(f, lo, hi, n_scan, idx, step):
    """:func:`first_bracket` with all points in one call (the same points, bit for bit)."""
    span = hi - lo
    x = np.concatenate([lo[None], lo + (np.arange(1, n_scan)[:, None] * step) * span])
    fx = f(x, idx)
    sign = np.sign(fx)
    hit = sign[:-1] * sign[1:] <= 0
    found = hit.any(axis=0)
    j = np.where(found, np.argmax(hit, axis=0), 0)  # not found: (lo, lo) as the scan leaves
    cols = np.arange(lo.size)
    a, fa = x[j, cols], fx[j, cols]
    b, fb = np.where(found, x[j + 1, cols], a), np.where(found, fx[j + 1, cols], fa)
    return a, b, fa, fb, found


def illinois(f, a, b, fa, fb, *, xtol: float, maxiter: int = 60, until: str = "bracket",
             idx=None, compact: bool = True):
    """Refine brackets ``[a, b]`` (flat, ``fa * fb <= 0``) of the problems ``idx``.

    Regula falsi with the Illinois modification (the retained end's value is halved when the
    same end is kept twice) and a bisection safeguard where the secant point leaves the
    bracket. A problem stops when

    * ``until="bracket"``: its bracket is narrower than ``xtol`` (a minimum step ``xtol/2``
      towards ``a``, as in Brent's method, collapses the bracket once ``b`` sits on the root);
      returns ``(x, converged)``, ``x`` the bracket end with the smaller residual;
    * ``until="step"``: two successive estimates agree to ``xtol`` (or the bracket is narrower
      than ``xtol``): one or two steps on tight, warm-started brackets; returns
      ``(x, done, (a, b, fa, fb))`` so that a caller can continue with more iterations.

    ``compact``: stopped problems leave the working arrays (the calls of ``f`` shrink with
    them); False keeps every problem in every call (a stopped one's further iterates are
    discarded: the same results), which costs fewer numpy calls per iteration when a call
    of ``f`` costs the same whatever its size (a small problem, :data:`propsched.bem.inflow.
    SMALL_PROBLEM`).
    """
    if until not in ("bracket", "step"):
        raise ValueError(f"illinois: until must be 'bracket' or 'step', got {until!r}")
    a, b = np.array(a, dtype=float), np.array(b, dtype=float)
    fa, fb = np.array(fa, dtype=float), np.array(fb, dtype=float)
    idx = np.arange(a.size) if idx is None else np.asarray(idx)
    bracket_mode = until == "bracket"
    x = np.where(np.abs(fa) < np.abs(fb), a, b)
    done = np.abs(b - a) < xtol
    if compact:
        _illinois_compacted(f, a, b, fa, fb, x, done, idx, xtol, maxiter, bracket_mode)
    else:
        _illinois_every(f, a, b, fa, fb, x, done, idx, xtol, maxiter, bracket_mode)
    if bracket_mode:
        x = np.where(np.abs(fa) < np.abs(fb), a, b)
        return x, np.abs(b - a) < max(xtol, 1e-12) * 10
    return x, done, (a, b, fa, fb)


def _illinois_compacted(f, a, b, fa, fb, x, done, idx, xtol, maxiter, bracket_mode):
    """:func:`illinois`'s iterations with the stopped problems leaving the working arrays
    (``compact``); writes the final state into ``a, b, fa, fb, x, done``."""
    # the iterating problems' state, compacted as problems drop out (written back on exit)
    act = np.flatnonzero(~done)
    aa, bb, faa, fbb, xa, gi = a[act], b[act], fa[act], fb[act], x[act], idx[act]
    for _ in range(maxiter):
        if act.size == 0:
            break
        with np.errstate(divide="ignore", invalid="ignore"):
            c = bb - fbb * (bb - aa) / (fbb - faa)
        if bracket_mode:
            tiny = np.abs(c - bb) < 0.5 * xtol  # a bracket end: the minimum step (aa != bb)
            c = np.where(tiny, bb + np.copysign(0.5 * xtol, aa - bb), c)
        inside = (c - aa) * (c - bb) < 0.0  # strictly inside (NaN, inf: not); else bisect
        c = np.where(inside, c, 0.5 * (aa + bb))
        fc = f(c, gi)
        aa, faa, _ = illinois_update(aa, faa, bb, fbb, fc)
        if bracket_mode:
            aa = np.where(fc == 0, c, aa)
            stop = np.abs(c - aa) < xtol
        else:
            stop = (np.abs(c - xa) < xtol) | (fc == 0) | (np.abs(c - aa) < xtol)
        bb, fbb, xa = c, fc, c
        if not stop.any():
            continue
        out = act[stop]
        a[out], fa[out], b[out], fb[out], x[out] = (aa[stop], faa[stop], bb[stop], fbb[stop],
                                                    xa[stop])
        done[out] = True
        go = ~stop
        act, aa, bb, faa, fbb, xa, gi = (v[go] for v in (act, aa, bb, faa, fbb, xa, gi))
    a[act], fa[act], b[act], fb[act], x[act] = aa, faa, bb, fbb, xa  # maxiter reached


def _illinois_every(f, a, b, fa, fb, x, done, idx, xtol, maxiter, bracket_mode):
    """:func:`illinois`'s iterations with every problem in every call of ``f`` (not
    ``compact``: a small problem): the iterates of :func:`_illinois_compacted` with fewer
    numpy calls: the state updated in place (``np.copyto``, cheaper than ``np.where`` on a
    few dozen elements, ~2x dearer on large arrays), the sign of ``fb`` carried from the
    previous step's ``fc``, 0-d array scalars (cheaper operands than Python floats, the
    same bits); a stopping problem's state is kept by masked writes into ``a, b, fa, fb,
    x, done``."""
    aa, bb, faa, fbb, xa = a.copy(), b.copy(), fa.copy(), fb.copy(), x.copy()
    left = ~done  # the problems still iterating
    tol, half_tol, half, zero = (np.array(v) for v in (xtol, 0.5 * xtol, 0.5, 0.0))
    s_fb = np.sign(fbb)
    running = bool(left.any())
    for _ in range(maxiter):
        if not running:
            break
        with np.errstate(divide="ignore", invalid="ignore"):
            c = bb - fbb * (bb - aa) / (fbb - faa)
        # (each correction only where some problem needs it: the same iterates, fewer
        # numpy calls on most steps)
        if bracket_mode:
            tiny = np.abs(c - bb) < half_tol  # a bracket end: the minimum step (aa != bb)
            if np.count_nonzero(tiny):
                np.copyto(c, bb + np.copysign(half_tol, aa - bb), where=tiny)
        inside = (c - aa) * (c - bb) < zero  # strictly inside (NaN, inf: not); else bisect
        if np.count_nonzero(inside) < inside.size:
            np.copyto(c, half * (aa + bb), where=~inside)
        fc = f(c, idx)
        # illinois_update in place: where fc has the sign of fbb aa stays and faa is
        # halved, elsewhere bb becomes the retained end
        s_fc = np.sign(fc)
        moved = s_fc != s_fb
        faa *= half
        np.copyto(aa, bb, where=moved)
        np.copyto(faa, fbb, where=moved)
        if bracket_mode:
            root = fc == zero
            if np.count_nonzero(root):
                np.copyto(aa, c, where=root)
            stop = np.abs(c - aa) < tol
        else:
            stop = (np.abs(c - xa) < tol) | (fc == zero) | (np.abs(c - aa) < tol)
        bb, fbb, xa, s_fb = c, fc, c, s_fc
        stop &= left
        if np.count_nonzero(stop):  # (cheaper than stop.any() on a few dozen elements)
            for dst, src in ((a, aa), (fa, faa), (b, bb), (fb, fbb), (x, xa)):
                np.copyto(dst, src, where=stop)
            done |= stop
            left &= ~stop
            running = np.count_nonzero(left) > 0
    if np.count_nonzero(left):  # maxiter reached
        for dst, src in ((a, aa), (fa, faa), (b, bb), (fb, fbb), (x, xa)):
            np.copyto(dst, src, where=left)


def illinois_update(a, fa, b, fb, fc, bracketed=True):
    """The retained end ``(a, fa)`` after a new point ``c`` (value ``fc``) replaces ``b``:
    where ``fc`` has the sign of ``fb`` the root stays between ``a`` and ``c`` and ``fa`` is
    halved (Illinois); otherwise, or where not ``bracketed`` (a plain secant step), ``b``
    becomes the retained end. Returns ``(a, fa, kept)``, ``kept`` where ``a`` stayed."""
    kept = np.sign(fc) == np.sign(fb)
    if bracketed is not True:
        kept &= bracketed
    return np.where(kept, a, b), np.where(kept, 0.5 * fa, fb), kept


class Brent:
    """Brent's minimisation (parabolic interpolation with a golden-section fallback; Brent
    1973, ch. 5) of ``n`` independent 1-D functions, all problems advanced together.

    State per problem: the bracket ``[a, b]``, the best point ``x`` and the two next best
    ``w``, ``v`` with their values, and optional payload arrays (e.g. the trimmed pitch at a
    point) that move with ``x``, ``w``, ``v``. ``live`` False freezes a problem.
    """

    def __init__(self, a, b, x, fx, w, fw, v, fv, *, xtol, live=None, payload=None):
        self.a, self.b = np.array(a, dtype=float), np.array(b, dtype=float)
        self.x, self.fx = np.array(x, dtype=float), np.array(fx, dtype=float)
        self.w, self.fw = np.array(w, dtype=float), np.array(fw, dtype=float)
        self.v, self.fv = np.array(v, dtype=float), np.array(fv, dtype=float)
        self.xtol = np.broadcast_to(np.asarray(xtol, dtype=float), self.x.shape)
        self.live = (np.ones(self.x.shape, dtype=bool) if live is None
                     else np.array(live, dtype=bool))
        self.e = self.b - self.a
        self.d = 0.5 * (self.b - self.a)
        # payloads at x, w, v: arrays of shape (n, ...)
        self.payload = ({} if payload is None else
                        {k: [np.array(p, dtype=float) for p in vals]
                         for k, vals in payload.items()})

    def propose(self):
        """``(act, u)``: the problems still iterating and their next trial points."""
        a, b, x = self.a, self.b, self.x
        xm = 0.5 * (a + b)
        tol1 = self.xtol + 1e-12 * np.abs(x)
        tol2 = 2.0 * tol1
        act = np.flatnonzero(self.live & (np.abs(x - xm) > tol2 - 0.5 * (b - a)))
        xa, aa, ba, xma, t1, t2 = x[act], a[act], b[act], xm[act], tol1[act], tol2[act]
        ea = self.e[act]
        with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
            r_ = (xa - self.w[act]) * (self.fx[act] - self.fv[act])
            q_ = (xa - self.v[act]) * (self.fx[act] - self.fw[act])
            p_ = (xa - self.v[act]) * q_ - (xa - self.w[act]) * r_
            q_ = 2.0 * (q_ - r_)
            p_ = np.where(q_ > 0, -p_, p_)
            q_ = np.abs(q_)
            para = ((np.abs(ea) > t1) & np.isfinite(p_) & np.isfinite(q_) & (q_ > 0)
                    & (np.abs(p_) < np.abs(0.5 * q_ * ea)) & (p_ > q_ * (aa - xa))
                    & (p_ < q_ * (ba - xa)))
            d_par = np.where(para, p_ / np.where(q_ > 0, q_, 1.0), 0.0)
        e_gold = np.where(xa >= xma, aa - xa, ba - xa)
        self.e[act] = np.where(para, self.d[act], e_gold)
        dn = np.where(para, d_par, _GOLD * e_gold)
        u_try = xa + dn
        toward_mid = np.where(xma - xa >= 0, 1.0, -1.0)
        dn = np.where(para & ((u_try - aa < t2) | (ba - u_try < t2)), t1 * toward_mid, dn)
        u = np.where(np.abs(dn) >= t1, xa + dn, xa + t1 * np.where(dn >= 0, 1.0, -1.0))
        self.d[act] = dn
        return act, u

    def tell(self, act, u, fu, payload_u=None) -> np.ndarray:
        """Take the values ``fu`` at the trial points ``u`` of problems ``act`` (payloads at
        ``u`` in ``payload_u``); returns where ``u`` became the best point."""
        xa, aa, ba = self.x[act], self.a[act], self.b[act]
        better = fu <= self.fx[act]
        self.a[act] = np.where(better, np.where(u >= xa, xa, aa), np.where(u < xa, u, aa))
        self.b[act] = np.where(better, np.where(u >= xa, ba, xa), np.where(u < xa, ba, u))
        wa, va = self.w[act], self.v[act]
        to_w = ~better & ((fu <= self.fw[act]) | (wa == xa))
        to_v = ~better & ~to_w & ((fu <= self.fv[act]) | (va == xa) | (va == wa))
        self._shift(act, better, to_w, to_v, (self.x, self.w, self.v), u)
        self._shift(act, better, to_w, to_v, (self.fx, self.fw, self.fv), fu)
        for key, slots in self.payload.items():
            self._shift(act, better, to_w, to_v, slots, np.asarray(payload_u[key]))
        return better

    @staticmethod
    def _shift(act, better, to_w, to_v, slots, new):
        """Brent's bookkeeping for one quantity held at (x, w, v): a better point becomes x
        (x moves to w, w to v); otherwise it replaces w or v where it beats them."""
        sx, sw, sv = slots
        xa, wa, va = sx[act], sw[act], sv[act]
        ext = (slice(None),) + (None,) * (np.ndim(new) - 1)
        b_, w_, v_ = better[ext], to_w[ext], to_v[ext]
        sv[act] = np.where(b_ | w_, wa, np.where(v_, new, va))
        sw[act] = np.where(b_, xa, np.where(w_, new, wa))
        sx[act] = np.where(b_, new, xa)

    def converged(self) -> np.ndarray:
        """Where the bracket around ``x`` is within the tolerance (Brent's stopping test)."""
        xm = 0.5 * (self.a + self.b)
        tol2 = 2.0 * (self.xtol + 1e-12 * np.abs(self.x))
        return np.abs(self.x - xm) <= tol2 - 0.5 * (self.b - self.a)

    def run(self, f, maxiter: int) -> None:
        """Iterate ``f(act, u) -> fu`` (or ``(fu, payload_u)`` with payloads) ``maxiter``
        times or until every problem has converged."""
        for _ in range(maxiter):
            act, u = self.propose()
            if act.size == 0:
                break
            out = f(act, u)
            if self.payload:
                self.tell(act, u, *out)
            else:
                self.tell(act, u, out)


@dataclass
class Root:
    """Outcome of :func:`secant_root` per problem (flat arrays): the last iterate ``x``, its
    value ``fx``, its payloads, and exactly one of ``converged`` (``|fx| <= ftol`` with a
    valid state, or a sign-changing bracket narrower than ``xtol``), ``failed`` (no root
    reachable: pushed against a bound short of it, or two steps without the function rising;
    or on the root but in an invalid state) or neither (``maxiter`` reached)."""

    x: np.ndarray
    fx: np.ndarray
    valid: np.ndarray  # the state at x is valid (e.g. the BEM status is OK)
    converged: np.ndarray
    failed: np.ndarray
    payload: dict
    slope: np.ndarray  # secant slope of the last two evaluations
    evaluations: int  # calls of f


def secant_root(f, a, fa, b, fb, lo, hi, *, ftol, maxiter: int, max_step: float,
                min_push: float, valid_b=None, payload=None, xtol: float = 0.0) -> Root:
    """Roots of ``n`` increasing functions inside the bounds ``[lo, hi]`` (flat arrays), from
    two points each (``b`` the newer): secant steps (at most ``max_step`` long) until the root
    is bracketed, then regula falsi with the Illinois modification (:func:`illinois_update`),
    which keeps the bracket. A problem stops when ``|f(b)| <= ftol`` (``converged`` if its
    state is valid, ``failed`` otherwise), when its bracket is narrower than ``xtol``
    (``converged``), or as ``failed`` when a step towards the root is cut by a bound or the
    function did not rise with ``x`` on two unbracketed steps (past a maximum, short of the
    root; each such step pushes on towards the root by at least ``min_push`` and twice the
    last step). Given a bracket (``fa`` and ``fb`` of opposite signs) the first step is
    already a safeguarded regula-falsi step: this is the refinement of a bracket scan.

    ``f(idx, c, ends) -> (fc, valid_c, payload_c)`` evaluates the problems ``idx`` (an index
    array) at ``c``; ``ends`` is ``(a, b, payload_a, payload_b)`` of those problems, from
    which a warm start can be predicted. ``payload``: ``{name: (at_a, at_b)}`` arrays of
    shape (n, ...) that move with the two points (e.g. the BEM inflow angles)."""
    a, b = np.array(a, dtype=float), np.array(b, dtype=float)
    fa, fb = np.array(fa, dtype=float), np.array(fb, dtype=float)
    n = b.size
    lo, hi = np.broadcast_to(lo, (n,)), np.broadcast_to(hi, (n,))
    ftol = np.broadcast_to(np.asarray(ftol, dtype=float), (n,))
    okb = np.ones(n, dtype=bool) if valid_b is None else np.array(valid_b, dtype=bool)
    pay = {k: [np.array(pa), np.array(pb)] for k, (pa, pb) in (payload or {}).items()}
    with np.errstate(divide="ignore", invalid="ignore"):
        last_slope = (fb - fa) / (b - a)
    done = (np.abs(fb) <= ftol) & okb
    failed = np.zeros(n, dtype=bool)
    n_stall = np.zeros(n, dtype=np.int8)
    n_eval = 0
    for _ in range(maxiter):
        act = np.flatnonzero(~(done | failed))
        if act.size == 0:
            break
        aa, fa_, bb, fb_ = a[act], fa[act], b[act], fb[act]
        bracketed = np.sign(fa_) * np.sign(fb_) < 0
        with np.errstate(divide="ignore", invalid="ignore"):
            slope = (fb_ - fa_) / (bb - aa)
            c = bb - fb_ / slope
        # not bracketed and not rising: past the maximum, or a local wiggle (e.g. the BEM
        # inflow root switching branch near stall); push on towards the root
        stalled = ~bracketed & ~(slope > 0)
        n_stall[act] += stalled
        push = np.where(fb_ < 0, 1.0, -1.0) * np.maximum(2.0 * np.abs(bb - aa), min_push)
        c = np.where(stalled, bb + push, c)
        c = np.where(bracketed, c, bb + np.clip(c - bb, -max_step, max_step))
        c = np.where(np.isfinite(c), c, 0.5 * (aa + bb))
        c_clipped = np.clip(c, lo[act], hi[act])
        # pushed against a bound while short of the root (unbracketed): unreachable
        out = (~bracketed & (c_clipped != c) & (c_clipped == bb)) | (n_stall[act] >= 2)
        failed[act[out]] = True
        keep = ~out
        act, c = act[keep], c_clipped[keep]
        if act.size == 0:
            break
        bracketed, fb_ = bracketed[keep], fb_[keep]
        ends = (a[act], b[act], {k: s[0][act] for k, s in pay.items()},
                {k: s[1][act] for k, s in pay.items()})
        fc, okc, pay_c = f(act, c, ends)
        n_eval += 1
        with np.errstate(divide="ignore", invalid="ignore"):
            last_slope[act] = (fc - fb_) / (c - b[act])
        # Illinois on a bracket, plain secant (a <- b) otherwise
        a[act], fa[act], keep_a = illinois_update(a[act], fa[act], b[act], fb_, fc, bracketed)
        for k, (pa, pb) in pay.items():
            ext = (slice(None),) + (None,) * (pa.ndim - 1)
            pa[act] = np.where(keep_a[ext], pa[act], pb[act])
            pb[act] = pay_c[k]
        b[act], fb[act], okb[act] = c, fc, okc
        hit = np.abs(fc) <= ftol[act]
        narrow = (np.sign(fa[act]) * np.sign(fc) < 0) & (np.abs(c - a[act]) < xtol)
        done[act] |= (hit | narrow) & okc
        failed[act] |= (hit | narrow) & ~okc  # on the root but not a valid state
    return Root(x=b, fx=fb, valid=okb, converged=done, failed=failed,
                payload={k: s[1] for k, s in pay.items()}, slope=last_slope,
                evaluations=n_eval)


@dataclass
class Minimum:
    """Outcome of :func:`bracketed_minimum` per problem: the best point ``x``, its value and
    payloads; ``converged`` where the bracket around ``x`` shrank to the tolerance or ``x``
    is a limit optimum (``at_limit``), False where ``maxiter`` ran out first and where the
    problem was not live."""

    x: np.ndarray
    fx: np.ndarray
    payload: dict
    converged: np.ndarray
    at_limit: np.ndarray


def bracketed_minimum(f, a, x, b, fa, fx, fb, *, xtol, maxiter: int, xrtol: float = 0.0,
                      live=None, edge_probe=None, payload=None) -> Minimum:
    """Minima of ``n`` 1-D functions on their brackets ``a <= x <= b`` (flat arrays; ``fx``
    not above ``fa``, ``fb``): Brent's method (:class:`Brent`) from ``x``, the bracket ends as
    its first ``w`` (the lower one) and ``v``, to the tolerance ``max(xtol, xrtol |x|)``.

    ``edge_probe`` (n,): where ``x`` is an end of its bracket (a limit of the search: the
    function fell towards it) and the distance is positive, one probe that far inside first;
    if it is not lower the optimum is the limit (``at_limit``, converged), else the limit
    becomes the bracket end and the probe ``x``. ``f(act, u, near) -> fu`` (or ``(fu,
    payload_u)`` with payloads) evaluates the problems ``act`` at ``u``; ``near`` is ``(x,
    w, fw, payload_x, payload_w)`` of those problems (the best point and its best neighbour,
    for a warm start). ``payload``: ``{name: (at_a, at_x, at_b)}`` of shape (n, ...)."""
    a, x, b = (np.array(v, dtype=float) for v in (a, x, b))
    fa, fx, fb = (np.array(v, dtype=float) for v in (fa, fx, fb))
    n = x.size
    live = np.ones(n, dtype=bool) if live is None else np.array(live, dtype=bool)
    pay = {k: [np.array(v, dtype=float) for v in vals] for k, vals in (payload or {}).items()}
    at_limit = np.zeros(n, dtype=bool)
    probe = (np.zeros(n) if edge_probe is None
             else np.broadcast_to(np.asarray(edge_probe, dtype=float), (n,)))
    top, bottom = live & (x == b) & (x > a), live & (x == a) & (x < b)
    k = np.flatnonzero((top | bottom) & (probe > 0))
    if k.size:
        on_top = top[k]
        u = np.clip(np.where(on_top, x[k] - probe[k], x[k] + probe[k]), a[k], b[k])
        other = np.where(on_top, a[k], b[k])
        f_other = np.where(on_top, fa[k], fb[k])
        near = (x[k], other, f_other, {n_: p[1][k] for n_, p in pay.items()},
                {n_: np.where(_ext(on_top, p[0]), p[0][k], p[2][k]) for n_, p in pay.items()})
        out = f(k, u, near)
        fu, pu = out if pay else (out, {})
        better = fu < fx[k]
        at_limit[k[~better]] = True
        live[k[~better]] = False
        kb, tb = k[better], on_top[better]
        # the limit becomes the bracket end on its side, the probe the new x
        for slots, vals in [((a, x, b), u), ((fa, fx, fb), fu)] + [
                (p, pu[n_]) for n_, p in pay.items()]:
            s_a, s_x, s_b = slots
            old_x = s_x[kb]
            s_b[kb] = np.where(_ext(tb, old_x), old_x, s_b[kb])
            s_a[kb] = np.where(_ext(tb, old_x), s_a[kb], old_x)
            s_x[kb] = vals[better]
    low_a = fa <= fb
    brent = Brent(a, b, x, fx, np.where(low_a, a, b), np.minimum(fa, fb),
                  np.where(low_a, b, a), np.maximum(fa, fb),
                  xtol=np.maximum(xtol, xrtol * np.abs(x)), live=live,
                  payload={n_: (p[1], np.where(_ext(low_a, p[0]), p[0], p[2]),
                                np.where(_ext(low_a, p[0]), p[2], p[0]))
                           for n_, p in pay.items()})

    def step(act, u):
        near = (brent.x[act], brent.w[act], brent.fw[act],
                {n_: v[0][act] for n_, v in brent.payload.items()},
                {n_: v[1][act] for n_, v in brent.payload.items()})
        return f(act, u, near)

    brent.run(step, maxiter)
    return Minimum(x=brent.x, fx=brent.fx, payload={n_: v[0] for n_, v in brent.payload.items()},
                   converged=at_limit | (live & brent.converged()), at_limit=at_limit)


def _ext(mask, like):
    """``mask`` (n,) broadcastable against ``like`` (n, ...)."""
    return mask.reshape(mask.shape + (1,) * (np.ndim(like) - 1))
