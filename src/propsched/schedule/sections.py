"""The per-section CasADi functions of the mission NLP: one blade element of one step.

``z = (Omega, pitch, alpha)`` are the element's unknowns (the angle of attack; the inflow
angle is ``phi = twist + pitch - alpha``), ``q`` (:data:`SECTION_FIELDS`) its data; the value
is ``[R, dT, dP]`` (Ning's residual, element thrust and power) from the shared BEM equations
:func:`propsched.bem.equations.inflow_residual` and :func:`propsched.bem.equations.section_loads`,
with exact AD Jacobian and weighted Hessian.
They are built once as tiny SX functions, optionally compiled to C, and mapped over all
steps x sections (:class:`BufferedMap`).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from functools import lru_cache
from pathlib import Path

import numpy as np

from propsched.bem.backend import CasadiOps
from propsched.bem.equations import LossModel, inflow_residual, section_loads
from propsched.reynolds import element_reynolds
from propsched.schedule.casadi_polars import MODEL_FIELDS, TRUSTED_FIELDS, SmoothPolars

SMOOTHING = 1e-3  # smooth |.|, max(.) width used in the NLP equations

#: Inputs ``q`` of the per-section function, in order (SI units); the four Mach fields feed the
#: Mach correction (:mod:`propsched.compressibility`) and are ignored by Mach-0 builds, the
#: kinematic viscosity the element Reynolds number (ignored by Re-less builds).
MACH_FIELDS = ("speed_of_sound", "thickness", "kappa", "mach_ref")
REYNOLDS_FIELDS = ("nu",)
#: the element's stall angles and lift extremes (Mach correction: no lift rise beyond them)
STALL_FIELDS = ("stall_alpha_min", "stall_alpha_max", "stall_cl_min", "stall_cl_max")
#: their slopes in ln Re at the expansion point (Reynolds-dependent builds)
STALL_SLOPE_FIELDS = tuple(f"{name}_x" for name in STALL_FIELDS)
SECTION_FIELDS = ("velocity", "rho", "r", "chord", "twist", "dr", "blades", "r_tip", "r_hub",
                  *MODEL_FIELDS, *MACH_FIELDS, *REYNOLDS_FIELDS, *TRUSTED_FIELDS,
                  *STALL_FIELDS, *STALL_SLOPE_FIELDS)
N_GEOM = 9
#: columns of ``q`` holding the spline's local model, the Mach-correction data and nu
MODEL_COLUMNS = slice(N_GEOM, N_GEOM + len(MODEL_FIELDS))
MACH_COLUMN = MODEL_COLUMNS.stop
NU_COLUMN = MACH_COLUMN + len(MACH_FIELDS)
TRUSTED_COLUMNS = slice(NU_COLUMN + 1, NU_COLUMN + 1 + len(TRUSTED_FIELDS))
STALL_COLUMNS = slice(TRUSTED_COLUMNS.stop, TRUSTED_COLUMNS.stop + len(STALL_FIELDS))
STALL_SLOPE_COLUMNS = slice(STALL_COLUMNS.stop, STALL_COLUMNS.stop + len(STALL_FIELDS))


@lru_cache(maxsize=8)
def section_functions(tip: bool = True, hub: bool = True, smoothing: float = SMOOTHING,
                      compressible: bool = False, reynolds: bool = False,
                      compressibility: str = "karman-tsien"):
    """CasADi SX functions of one blade element of one step (``compressible``: polars
    corrected to the element Mach number by the model ``compressibility``,
    :meth:`SmoothPolars.local_model_mach`; ``reynolds``: the polar's local model also in the
    element's ``ln Re = ln(c sqrt(V^2 + (Omega r)^2) / nu)``).

    ``val(z, q) -> [R, dT, dP]`` with ``z = (Omega, pitch, alpha)`` (inflow angle
    ``phi = twist + pitch - alpha``) and ``q`` = SECTION_FIELDS:
    Ning's residual, the element thrust ``dT/dr dr`` [N] and power ``Omega dQ/dr dr`` [W];
    ``jac(z, q) -> vec(d[R, dT, dP]/dz)`` (column-major 3x3); ``hess(z, q, w) -> upper triangle
    (00, 01, 02, 11, 12, 22)`` of ``d2(w . [R, dT, dP])/dz2``.
    """
    import casadi as ca

    z = ca.SX.sym("z", 3)
    q = ca.SX.sym("q", len(SECTION_FIELDS))
    omega, pitch, alpha = z[0], z[1], z[2]
    v, rho, r, chord, twist, dr, blades, r_tip, r_hub = (q[k] for k in range(N_GEOM))
    model = [q[k] for k in range(MODEL_COLUMNS.start, MODEL_COLUMNS.stop)]
    ops = CasadiOps()
    x = dx = None
    if reynolds:
        # z[2] is the position in the trusted range at the element's Re (0: its lower edge,
        # 1: its upper edge); the range is linear in ln Re about the expansion point x0
        x = ca.log(element_reynolds(chord, v, omega, r, q[NU_COLUMN], ops))
        tlo, tlo_x, thi, thi_x = (q[k] for k in range(TRUSTED_COLUMNS.start,
                                                      TRUSTED_COLUMNS.stop))
        dx = x - model[MODEL_FIELDS.index("x0")]
        lo = tlo + tlo_x * dx
        alpha = lo + z[2] * (thi + thi_x * dx - lo)
    else:
        model = model[:7]  # the alpha-only model
    phi = twist + pitch - alpha
    kw = {"theta": twist + pitch, "r": r, "chord": chord, "blades": blades, "r_tip": r_tip,
          "r_hub": r_hub, "velocity": v, "omega": omega,
          "polar": SmoothPolars.local_model(*model, x=x),
          "loss": LossModel(tip=tip, hub=hub, smoothing=smoothing), "ops": ops}
    if compressible:
        thickness, kappa, mach_ref = (q[MACH_COLUMN + k] for k in range(1, len(MACH_FIELDS)))
        stall = [q[k] for k in range(STALL_COLUMNS.start, STALL_COLUMNS.stop)]
        if reynolds:  # linear in ln Re about x0, like the trusted range
            stall = [s + q[k] * dx for s, k in zip(
                stall, range(STALL_SLOPE_COLUMNS.start, STALL_SLOPE_COLUMNS.stop), strict=True)]
        kw["polar"] = SmoothPolars.local_model_mach(
            *model, thickness=thickness, kappa=kappa, mach_ref=mach_ref, stall=stall, ops=ops,
            smoothing=smoothing, x=x, compressibility=compressibility)
        kw["speed_of_sound"] = q[MACH_COLUMN]
    residual = inflow_residual(phi, **kw)[0]
    loads = section_loads(phi, rho=rho, **kw)
    out = ca.vertcat(residual, loads.dT_dr * dr, loads.dQ_dr * dr * omega)
    w = ca.SX.sym("w", 3)
    hess = ca.hessian(ca.dot(w, out), z)[0]
    upper = ca.vertcat(hess[0, 0], hess[0, 1], hess[0, 2], hess[1, 1], hess[1, 2], hess[2, 2])
    val = ca.Function("sec_val", [z, q], [ca.cse(out)])
    jac = ca.Function("sec_jac", [z, q], [ca.cse(ca.vec(ca.jacobian(out, z)))])
    hes = ca.Function("sec_hess", [z, q, w], [ca.cse(upper)])
    return val, jac, hes


def set_mach_columns(q, speed_of_sound, section_mach, step, section, stall=None) -> None:
    """Fill the :data:`MACH_FIELDS` columns of the instance inputs ``q`` (rows = instances of
    steps ``step`` and sections ``section``) for a Mach-corrected build, and the
    :data:`STALL_FIELDS` from ``stall`` (4 arrays per section, or per instance)."""
    if stall is not None:
        for k, col in enumerate(range(STALL_COLUMNS.start, STALL_COLUMNS.stop)):
            values = np.asarray(stall[k])
            q[:, col] = values[section] if values.shape[-1] != q.shape[0] else values
    if speed_of_sound is None:
        raise ValueError("a Mach-corrected NLP needs MissionData.speed_of_sound")
    q[:, MACH_COLUMN] = speed_of_sound[step]
    q[:, MACH_COLUMN + 1] = section_mach.thickness[section]
    q[:, MACH_COLUMN + 2] = section_mach.kappa[section]
    q[:, MACH_COLUMN + 3] = section_mach.mach_ref[section]


def _cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "propsched" / "casadi"


@lru_cache(maxsize=8)
def compiled_section_functions(tip: bool = True, hub: bool = True,
                               smoothing: float = SMOOTHING, compressible: bool = False,
                               reynolds: bool = False, compressibility: str = "karman-tsien"):
    """:func:`section_functions` compiled to C (CasADi code generation + the system C compiler,
    cached on disk by a hash of the generated source), about 4x faster than CasADi's virtual
    machine. Falls back to the uncompiled functions when no compiler works or when
    ``PROPSCHED_NO_JIT=1``; the second return value says which is used."""
    import casadi as ca

    funs = section_functions(tip, hub, smoothing, compressible, reynolds, compressibility)
    if os.environ.get("PROPSCHED_NO_JIT", "") not in ("", "0"):
        return funs, "casadi virtual machine (PROPSCHED_NO_JIT set)"
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        return funs, "casadi virtual machine (no C compiler found)"
    try:
        cg = ca.CodeGenerator("propsched_sections.c", {"with_header": False})
        for f in funs:
            cg.add(f)
        src = cg.dump()
        key = hashlib.sha1((src + ca.__version__).encode()).hexdigest()[:16]
        folder = _cache_dir()
        lib = folder / f"sections_{key}.so"
        if not lib.exists():
            folder.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryDirectory(dir=folder) as tmp:
                c_file = os.path.join(tmp, "sections.c")
                so_tmp = os.path.join(tmp, "sections.so")
                with open(c_file, "w") as fh:
                    fh.write(src)
                subprocess.run([cc, "-O2", "-fPIC", "-shared", c_file, "-o", so_tmp, "-lm"],
                               check=True, capture_output=True, timeout=120)
                os.replace(so_tmp, lib)
        return tuple(ca.external(f.name(), str(lib)) for f in funs), f"compiled C ({lib.name})"
    except (OSError, subprocess.SubprocessError, RuntimeError) as exc:
        return funs, f"casadi virtual machine (compilation failed: {str(exc)[:80]})"


#: Instances per mapped call of :class:`BufferedMap`. CasADi stores a dense (k, n) argument's
#: pattern with one row index per entry, so one map over all n instances held ~40 bytes per
#: input entry (150 MiB for the three maps at 10 000 steps); chunks of this size hold ~1 MiB
#: whatever n, for a Python loop of n / CHUNK calls per evaluation (~1 us each).
CHUNK = 4096


class BufferedMap:
    """A CasADi function evaluated in place on numpy arrays for ``n`` instances (rows =
    instances, C order = CasADi's column-major layout of the (k, n) inputs), in chunks of
    :data:`CHUNK` instances: one mapped function per chunk size (at most two), one buffer per
    chunk, each bound once to its rows of the inputs and of ``out``."""

    def __init__(self, fun, n: int, inputs: list[np.ndarray], out_width: int,
                 chunk: int = CHUNK):
        self.inputs = inputs
        self.out = np.zeros((n, out_width))
        mapped: dict[int, object] = {}
        self._calls = []
        for start in range(0, n, chunk):
            rows = slice(start, min(start + chunk, n))
            size = rows.stop - rows.start
            if size not in mapped:
                mapped[size] = fun.map(size)
            buf, call = mapped[size].buffer()
            for i, a in enumerate(inputs):
                buf.set_arg(i, memoryview(a[rows]))
            buf.set_res(0, memoryview(self.out[rows]))
            self._calls.append((buf, call))  # the buffer must outlive its call

    def __call__(self) -> np.ndarray:
        for _, call in self._calls:
            call()
        return self.out
