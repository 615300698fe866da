"""Where the memory of ``propsched schedule`` goes (``python scripts/bench_memory.py --help``).

Runs ``python -m propsched schedule MISSION ...`` in this process with the phases of
:func:`propsched.schedule.run.solve_mission` wrapped: building each mode's problem (the NLP
layout, the CasADi section maps, the Ipopt solver), every Ipopt solve, the no-go enumeration,
the exact-BEM polish, the baseline restart, the diagnostics and the output writing. For every
phase it prints the resident set size (``VmRSS`` of ``/proc/self/status``) before and after and
the peak inside the phase (``VmHWM``, reset at every phase boundary by writing 5 to
``/proc/self/clear_refs``; Linux only). After each problem is built it prints the bytes held by
the NLP's numpy arrays (layout index blocks and patterns, the section-map buffers) and the
nonzeros of the CasADi Jacobian/Hessian patterns. ``--tracemalloc`` adds the numpy/Python
allocations alive after each phase (slow: use at 2 000 steps or fewer).

Target (issue 16): 10 000 steps ``--mode both --nogo missions/nogo_paper.json`` <= 1 GB peak.
Example::

    PYTHONPATH=src python scripts/bench_memory.py /work/prof/reference_2000.csv \\
        --mode both --nogo missions/nogo_paper.json
"""

from __future__ import annotations

import argparse
import functools
import sys
import tempfile
import time

import numpy as np

MIB = 1024.0 * 1024.0


def status_kib(*keys: str) -> dict[str, int]:
    out = {}
    with open("/proc/self/status") as fh:
        for line in fh:
            name, _, rest = line.partition(":")
            if name in keys:
                out[name] = int(rest.split()[0])
    return out


def reset_peak() -> bool:
    try:
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")
        return True
    except OSError:
        return False


class Phases:
    """Nested phases with RSS before/after and the peak inside each (children included)."""

    def __init__(self, traced: bool):
        self.stack: list[dict] = []
        self.rows: list[dict] = []
        self.traced = traced

    def _hwm(self) -> float:
        return status_kib("VmHWM")["VmHWM"] / 1024.0

    def _rss(self) -> float:
        return status_kib("VmRSS")["VmRSS"] / 1024.0

    def enter(self, name: str) -> dict:
        hwm = self._hwm()
        for f in self.stack:
            f["peak"] = max(f["peak"], hwm)
        reset_peak()
        frame = {"name": name, "depth": len(self.stack), "before": self._rss(), "peak": 0.0,
                 "t0": time.perf_counter()}
        self.rows.append(frame)
        self.stack.append(frame)
        return frame

    def leave(self, frame: dict) -> None:
        frame["peak"] = max(frame["peak"], self._hwm())
        frame["after"] = self._rss()
        frame["wall"] = time.perf_counter() - frame["t0"]
        if self.traced:
            import tracemalloc

            frame["traced"] = tracemalloc.get_traced_memory()[0] / MIB
        self.stack.pop()
        for f in self.stack:
            f["peak"] = max(f["peak"], frame["peak"])
        reset_peak()

    def wrap(self, owner, attr: str, name=None):
        fun = getattr(owner, attr)

        @functools.wraps(fun)
        def wrapped(*args, **kwargs):
            label = name(*args, **kwargs) if callable(name) else (name or attr)
            frame = self.enter(label)
            try:
                return fun(*args, **kwargs)
            finally:
                self.leave(frame)

        setattr(owner, attr, wrapped)

    def collapsed(self) -> list[dict]:
        """Consecutive rows of the same phase at the same depth merged (count, summed wall,
        largest peak, RSS before the first and after the last); children inside them go."""
        out: list[dict] = []
        for r in self.rows:
            last = out[-1] if out else None
            if last is not None and (last["name"], last["depth"]) == (r["name"], r["depth"]):
                last.update(n=last["n"] + 1, wall=last["wall"] + r["wall"],
                            peak=max(last["peak"], r["peak"]), after=r["after"],
                            traced=r.get("traced"))
            elif last is not None and r["depth"] > last["depth"] and last["n"] > 1:
                continue
            else:
                out.append(dict(r, n=1))
        return out

    def print(self, collapse: bool = True) -> None:
        print(f"{'phase':<50} {'wall s':>7} {'RSS in':>8} {'RSS out':>8} {'peak':>8}"
              + (f" {'traced':>8}" if self.traced else "") + "   [MiB]")
        for r in (self.collapsed() if collapse else [dict(r, n=1) for r in self.rows]):
            name = r["name"] + (f" x{r['n']}" if r["n"] > 1 else "")
            line = (f"{'  ' * r['depth'] + name:<50} {r['wall']:7.1f} {r['before']:8.0f} "
                    f"{r['after']:8.0f} {r['peak']:8.0f}")
            if self.traced:
                line += f" {r.get('traced') or float('nan'):8.0f}"
            print(line)


def array_bytes(obj, seen=None, depth=0) -> int:
    """Bytes of the numpy arrays reachable from ``obj`` through attributes, dicts, lists,
    tuples and dataclass fields (each array counted once, views by their base)."""
    seen = set() if seen is None else seen
    if id(obj) in seen or depth > 6:
        return 0
    seen.add(id(obj))
    if isinstance(obj, np.ndarray):
        base = obj if obj.base is None else obj.base
        if isinstance(base, np.ndarray) and id(base) not in seen and base is not obj:
            seen.add(id(base))
            return base.nbytes
        return obj.nbytes if obj.base is None else 0
    if isinstance(obj, dict):
        return sum(array_bytes(v, seen, depth + 1) for v in obj.values())
    if isinstance(obj, (list, tuple)):
        return sum(array_bytes(v, seen, depth + 1) for v in obj)
    d = getattr(obj, "__dict__", None)
    if d is not None and type(obj).__module__.startswith("propsched"):
        return sum(array_bytes(v, seen, depth + 1) for v in d.values())
    return 0


def nlp_sizes(nlp) -> str:
    lay = nlp.layout
    parts = {"layout": array_bytes(lay)}
    for name in ("_val_jac", "_hes"):
        m = getattr(nlp, name, None)
        if m is not None:
            parts[f"map{name}"] = m.out.nbytes
    parts["z,q,w inputs"] = sum(getattr(nlp, a).nbytes for a in ("_z", "_q", "_w")
                                if getattr(nlp, a, None) is not None)
    parts["nlp other"] = array_bytes(nlp) - sum(parts.values())
    text = ", ".join(f"{k} {v / MIB:.1f}" for k, v in parts.items())
    return (f"nx {nlp.nx}, ng {nlp.ng}, jac nnz {nlp.jac_sp.nnz()}, hess nnz "
            f"{nlp.hess_sp.nnz()}; numpy MiB: {text}")


def install(phases: Phases) -> list[str]:
    from propsched.commands import schedule as cmd
    from propsched.schedule import diagnostics as diag_mod
    from propsched.schedule import nlp as nlp_mod
    from propsched.schedule import problem as prob_mod
    from propsched.schedule import run

    notes: list[str] = []
    original_init = prob_mod.ModeProblem.__init__

    def init(self, mode, *args, **kwargs):
        frame = phases.enter(f"build {mode} problem")
        try:
            original_init(self, mode, *args, **kwargs)
        finally:
            phases.leave(frame)
        if hasattr(self, "nlp") and self.nlp is not None:
            notes.append(f"{mode} ({self.mission.n_steps} steps): {nlp_sizes(self.nlp)}")

    prob_mod.ModeProblem.__init__ = init
    phases.wrap(nlp_mod, "Layout", "Layout (block table)")
    phases.wrap(nlp_mod, "BufferedMap", "section map buffers")
    phases.wrap(nlp_mod.MissionNLP, "solve", lambda self, *a, **k: f"Ipopt solve "
                f"({self.n_u} rpm variables)")
    phases.wrap(prob_mod.ModeProblem, "trim", "numpy trim")
    phases.wrap(run, "solve_mode", lambda built: f"mode {built.problem.mode}")
    phases.wrap(run, "enumerate_bands", "no-go enumeration")
    phases.wrap(run, "nearest_edge_rule", "nearest-edge rule")
    phases.wrap(run, "_polish_solution", "exact-BEM evaluate + polish")
    phases.wrap(run, "safeguard", "baseline restart check")
    phases.wrap(diag_mod, "diagnose", "diagnostics (power map)")  # called by run.py
    if hasattr(cmd, "diagnose"):  # the command's own call (beside the figure child)
        phases.wrap(cmd, "diagnose", "diagnostics (power map)")
    phases.wrap(cmd, "write_all", "write outputs")
    return notes


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("mission")
    ap.add_argument("--mode", default="both")
    ap.add_argument("--nogo", default="none")
    ap.add_argument("--tracemalloc", action="store_true",
                    help="also trace numpy/Python allocations (slow)")
    ap.add_argument("--out", default=None, help="output folder (default: a temporary one)")
    ap.add_argument("--no-collapse", action="store_true",
                    help="print every phase (default: solves and trims inside a mode summed)")
    args, rest = ap.parse_known_args(argv)
    if not reset_peak():
        print("cannot reset VmHWM (/proc/self/clear_refs): peaks are cumulative")
    if args.tracemalloc:
        import tracemalloc

        tracemalloc.start()
    phases = Phases(args.tracemalloc)
    notes = install(phases)
    from propsched.commands.main import main as cli_main

    with tempfile.TemporaryDirectory() as tmp:
        out = args.out or f"{tmp}/out"
        t0 = time.perf_counter()
        top = phases.enter("schedule (whole command)")
        code = cli_main(["schedule", args.mission, "--mode", args.mode, "--nogo", args.nogo,
                         "--plots", "none", "--out", out, *rest])
        phases.leave(top)
        wall = time.perf_counter() - t0
    hwm = status_kib("VmHWM", "VmRSS")
    print()
    phases.print(collapse=not args.no_collapse)
    print()
    for n in notes:
        print(n)
    print(f"\nexit {code}, {wall:.1f} s; whole-process peak: see /usr/bin/time -v (VmHWM is "
          f"reset per phase here; final VmRSS {hwm['VmRSS'] / 1024:.0f} MiB)")
    return code


if __name__ == "__main__":
    sys.exit(main())
