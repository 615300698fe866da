"""The per-section CasADi functions of the mission NLP: one blade element of one step.

``z = (Omega, pitch, alpha)`` are the element's unknowns (the angle of attack; the inflow
angle is ``phi = twist + pitch - alpha``), ``q`` its data, laid out by name
(:class:`SectionLayout`, :data:`SECTION`; written by :class:`SectionData`); the value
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

#: The named fields of the per-instance input ``q`` of the section functions (SI units), in
#: groups: the element's flight condition and geometry; the polar's local model
#: (:data:`propsched.schedule.casadi_polars.MODEL_FIELDS`); the Mach-correction data
#: (ignored by Mach-0 builds); the kinematic viscosity of the element Reynolds number and the
#: trusted range at it (ignored by Re-less builds); the element's stall angles and lift
#: extremes (Mach correction: no lift rise beyond them) and their slopes in ln Re (Re builds).
GEOMETRY_FIELDS = ("velocity", "rho", "r", "chord", "twist", "dr", "blades", "r_tip", "r_hub")
MACH_FIELDS = ("speed_of_sound", "thickness", "kappa", "mach_ref")
REYNOLDS_FIELDS = ("nu",)
STALL_FIELDS = ("stall_alpha_min", "stall_alpha_max", "stall_cl_min", "stall_cl_max")
STALL_SLOPE_FIELDS = tuple(f"{name}_x" for name in STALL_FIELDS)
SECTION_FIELDS = (*GEOMETRY_FIELDS, *MODEL_FIELDS, *MACH_FIELDS, *REYNOLDS_FIELDS,
                  *TRUSTED_FIELDS, *STALL_FIELDS, *STALL_SLOPE_FIELDS)


class SectionLayout:
    """The named column layout of the section input ``q``: one place that says which
    column holds which field, used by the CasADi functions (:func:`section_functions`, on the
    symbol ``q`` of one instance) and by the NLP's data (:class:`SectionData`, on the (M, k)
    array of all instances)."""

    def __init__(self, fields: tuple[str, ...] = SECTION_FIELDS):
        self.fields = fields
        self._column = {name: k for k, name in enumerate(fields)}
        if len(self._column) != len(fields):
            raise ValueError("section input fields must be unique")

    @property
    def width(self) -> int:
        return len(self.fields)

    def column(self, name: str) -> int:
        return self._column[name]

    def columns(self, names) -> slice:
        """The contiguous columns of the group ``names`` (in that order)."""
        start = self._column[names[0]]
        if [self._column[n] for n in names] != list(range(start, start + len(names))):
            raise ValueError(f"fields {names} are not contiguous in the section input")
        return slice(start, start + len(names))

    def take(self, q, names) -> list:
        """``[q[column(n)] for n in names]``: the fields of one instance's input (a CasADi
        symbol or a numpy vector)."""
        return [q[self._column[n]] for n in names]

    def vector(self, **values) -> np.ndarray:
        """One instance's ``q`` from field values by name (unnamed fields 0)."""
        q = np.zeros(self.width)
        for name, value in values.items():
            q[self._column[name]] = value
        return q


#: the layout of the NLP's section input
SECTION = SectionLayout()


class SectionData:
    """The section inputs ``q`` (M, :attr:`SectionLayout.width`) of M instances, written and
    read by field name (columns are views into ``array``, which the mapped CasADi functions
    read in place)."""

    def __init__(self, n: int, layout: SectionLayout = SECTION):
        self.layout = layout
        self.array = np.zeros((n, layout.width))

    def __getitem__(self, name: str) -> np.ndarray:
        return self.array[:, self.layout.column(name)]

    def __setitem__(self, name: str, values) -> None:
        self.array[:, self.layout.column(name)] = values

    def set_group(self, names, values, rows=slice(None)) -> None:
        """Fields ``names`` of instances ``rows`` from ``values`` (k, n_rows) (one row per
        field)."""
        self.array[rows, self.layout.columns(names)] = np.asarray(values).reshape(
            len(names), -1).T


@lru_cache(maxsize=8)
def section_functions(tip: bool = True, hub: bool = True, smoothing: float = SMOOTHING,
                      compressible: bool = False, reynolds: bool = False,
                      compressibility: str = "karman-tsien"):
    """CasADi SX functions of one blade element of one step (``compressible``: polars
    corrected to the element Mach number by the model ``compressibility``,
    :meth:`SmoothPolars.local_model_mach`; ``reynolds``: the polar's local model also in the
    element's ``ln Re = ln(c sqrt(V^2 + (Omega r)^2) / nu)``).

    ``val_jac(z, q) -> [R, dT, dP, vec(d[R, dT, dP]/dz)]`` with ``z = (Omega, pitch, alpha)``
    (inflow angle ``phi = twist + pitch - alpha``) and ``q`` laid out as :data:`SECTION`:
    Ning's residual, the element thrust ``dT/dr dr`` [N] and power ``Omega dQ/dr dr`` [W],
    then their Jacobian (column-major 3x3); ``hess(z, q, w) -> upper triangle
    (00, 01, 02, 11, 12, 22)`` of ``d2(w . [R, dT, dP])/dz2``.

    The values and the Jacobian are one function: the Jacobian's expressions contain the
    values', so one pass gives both (measured, 3 193 instances of the reference mission:
    1.87 ms against 1.08 + 1.73 ms for separate value and Jacobian functions, the same
    values bit for bit). Ipopt asks for the Jacobian at every point it accepts, so only a
    rejected trial point pays for a Jacobian it does not need (+0.8 ms there); points with a
    Jacobian among those evaluated, measured: 75 of 75 (missions/reference_103.csv), 69 of
    69 (regional_hop_44), 27 of 47 (velis_class).
    """
    import casadi as ca

    z = ca.SX.sym("z", 3)
    q = ca.SX.sym("q", SECTION.width)
    omega, pitch, alpha = z[0], z[1], z[2]
    v, rho, r, chord, twist, dr, blades, r_tip, r_hub = SECTION.take(q, GEOMETRY_FIELDS)
    model = SECTION.take(q, MODEL_FIELDS)
    ops = CasadiOps()
    x = dx = None
    if reynolds:
        # z[2] is the position in the trusted range at the element's Re (0: its lower edge,
        # 1: its upper edge); the range is linear in ln Re about the expansion point x0
        (nu,) = SECTION.take(q, REYNOLDS_FIELDS)
        x = ca.log(element_reynolds(chord, v, omega, r, nu, ops))
        tlo, tlo_x, thi, thi_x = SECTION.take(q, TRUSTED_FIELDS)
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
        speed_of_sound, thickness, kappa, mach_ref = SECTION.take(q, MACH_FIELDS)
        stall = SECTION.take(q, STALL_FIELDS)
        if reynolds:  # linear in ln Re about x0, like the trusted range
            stall = [s + s_x * dx for s, s_x in zip(
                stall, SECTION.take(q, STALL_SLOPE_FIELDS), strict=True)]
        kw["polar"] = SmoothPolars.local_model_mach(
            *model, thickness=thickness, kappa=kappa, mach_ref=mach_ref, stall=stall, ops=ops,
            smoothing=smoothing, x=x, compressibility=compressibility)
        kw["speed_of_sound"] = speed_of_sound
    residual = inflow_residual(phi, **kw)[0]
    loads = section_loads(phi, rho=rho, **kw)
    out = ca.vertcat(residual, loads.dT_dr * dr, loads.dQ_dr * dr * omega)
    w = ca.SX.sym("w", 3)
    hess = ca.hessian(ca.dot(w, out), z)[0]
    upper = ca.vertcat(hess[0, 0], hess[0, 1], hess[0, 2], hess[1, 1], hess[1, 2], hess[2, 2])
    val_jac = ca.Function("sec_val_jac", [z, q],
                          [ca.cse(ca.vertcat(out, ca.vec(ca.jacobian(out, z))))])
    hes = ca.Function("sec_hess", [z, q, w], [ca.cse(upper)])
    return val_jac, hes


def set_mach_columns(data: SectionData, speed_of_sound, section_mach, step, section,
                     stall=None) -> None:
    """Fill the :data:`MACH_FIELDS` of the instance inputs ``data`` (rows = instances of
    steps ``step`` and sections ``section``) for a Mach-corrected build, and the
    :data:`STALL_FIELDS` from ``stall`` (4 arrays per section)."""
    if stall is not None:
        for name, values in zip(STALL_FIELDS, stall, strict=True):
            data[name] = np.asarray(values)[section]
    if speed_of_sound is None:
        raise ValueError("a Mach-corrected NLP needs MissionData.speed_of_sound")
    data["speed_of_sound"] = speed_of_sound[step]
    data["thickness"] = section_mach.thickness[section]
    data["kappa"] = section_mach.kappa[section]
    data["mach_ref"] = section_mach.mach_ref[section]


def _cache_dir(cache_home: str | None) -> Path:
    base = cache_home or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "propsched" / "casadi"


@lru_cache(maxsize=8)
def compiled_section_functions(tip: bool = True, hub: bool = True,
                               smoothing: float = SMOOTHING, compressible: bool = False,
                               reynolds: bool = False, compressibility: str = "karman-tsien",
                               *, jit: bool = True, compiler: str | None = None,
                               cache_home: str | None = None):
    """:func:`section_functions` compiled to C (CasADi code generation + the C compiler
    ``compiler``, default ``cc`` or ``gcc`` on the PATH; cached on disk under
    ``cache_home``/propsched/casadi, default ``~/.cache``, by a hash of the generated source),
    about 4x faster than CasADi's virtual machine. Falls back to the uncompiled functions when
    no compiler works or when ``jit`` is False (the run configuration's
    :attr:`~propsched.config.RunConfig.jit`); the second return value says which is used."""
    import casadi as ca

    funs = section_functions(tip, hub, smoothing, compressible, reynolds, compressibility)
    if not jit:
        return funs, "casadi virtual machine (JIT compilation off)"
    cc = compiler or shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        return funs, "casadi virtual machine (no C compiler found)"
    try:
        cg = ca.CodeGenerator("propsched_sections.c", {"with_header": False})
        for f in funs:
            cg.add(f)
        src = cg.dump()
        key = hashlib.sha1((src + ca.__version__).encode()).hexdigest()[:16]
        folder = _cache_dir(cache_home)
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
