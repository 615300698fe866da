"""The Python API of propsched: the library calls behind the CLI.

    from propsched import load_propeller, analyze, design_propeller, campbell, schedule_mission
    from propsched import load_mission, load_nogo, Limits

Each function takes and returns the objects the CLI uses (:class:`~propsched.geometry.Propeller`,
:class:`~propsched.schedule.mission.Mission`, :class:`~propsched.structure.nogo.NogoBand`,
:class:`~propsched.schedule.result.ScheduleResult`, ...). Inputs are SI unless a name carries
its unit (``rpm``, ``_deg``, ``_kW``), as in the CSV files. Every result has

* ``to_dataframe()``: the table the CLI writes as CSV, with the same columns and units;
* ``write(out_dir)``: the data files (CSV, JSON) the CLI writes to its output folder,
  returning the paths written; :func:`write_figures` draws the CLI's figures beside them.

Bad input raises :class:`~propsched.errors.UserError` with the message the CLI prints.

:func:`configure` applies the process settings the CLI applies at start-up
(:mod:`propsched.runtime`); the results are the same without it.
"""

from __future__ import annotations

import math
import numbers
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import pandas as pd

from propsched import runtime
from propsched.analysis import COLUMNS, performance_columns, performance_table
from propsched.bem import LossModel
from propsched.config import RunConfig, use
from propsched.config import current as current_config
from propsched.envelope import Envelope, resolve
from propsched.errors import UserError
from propsched.geometry import Propeller, load_propeller
from propsched.io import write_csv_atomic
from propsched.structure.nogo import NogoBand, load_nogo, save_nogo
from propsched.structure.stations import BladeStations, Material

if TYPE_CHECKING:
    from propsched.design.outputs import DesignSettings, StudyOutputs
    from propsched.design.study import RunResult
    from propsched.schedule.branch import Band
    from propsched.schedule.limits import Limits
    from propsched.schedule.mission import Mission
    from propsched.schedule.result import ScheduleResult
    from propsched.structure.campbell import CampbellResult
    from propsched.structure.resonance import Crossing

#: names re-exported from the modules that define them, imported on first use: the design
#: (pymoo) and schedule (CasADi) stacks load only when asked for
LAZY = {"Limits": "propsched.schedule.limits", "Mission": "propsched.schedule.mission",
        "ScheduleResult": "propsched.schedule.result"}


def __getattr__(name: str):
    if name in LAZY:
        import importlib

        return getattr(importlib.import_module(LAZY[name]), name)
    raise AttributeError(f"module 'propsched.api' has no attribute {name!r}")


__all__ = ["Analysis", "CampbellRun", "DesignStudy", "Limits", "Material", "Mission",
           "NogoBand", "Propeller", "ScheduleResult", "UserError", "analyze", "analyze_point",
           "campbell", "configure", "design_propeller", "load_mission", "load_nogo",
           "load_propeller",
           "schedule_mission", "write_figures"]


def configure(**changes) -> runtime.Settings:
    """Apply to this process what the ``propsched`` command applies when it starts
    (:class:`propsched.runtime.Settings`, every item on unless ``changes`` turns it off, e.g.
    ``configure(numba_cache=False)``): the BEM threads share one malloc arena, the heap's free
    pages go back to the system before each Ipopt solve, pymoo's AGE-MOEA functions are kept in
    numba's on-disk cache. Results are the same without it; memory peaks and the first design
    study's start-up are not. Returns the settings in force."""
    return runtime.configure(**changes)


def _propeller(propeller) -> Propeller:
    """A Propeller from a Propeller, a propeller JSON path, or None (the bundled one)."""
    if isinstance(propeller, Propeller):
        return propeller
    return load_propeller(None if propeller is None else str(propeller))


def _run_config(config: RunConfig | None, prop: Propeller | None = None) -> RunConfig:
    """The physics a call runs under: ``config`` when given; else the active configuration
    (:func:`propsched.config.current`) with, where it names no database (``ncrit`` and
    ``polars`` unset), the transition setting the propeller names (``Propeller.ncrit``, from
    its JSON's ``"polars"`` block: a designed propeller flies on the polars it was designed
    with, as on the command line)."""
    if config is not None:
        return config
    cfg = current_config()
    if prop is not None and prop.ncrit is not None and cfg.ncrit is None and not cfg.polars:
        cfg = cfg.replace(ncrit=prop.ncrit)
    return cfg


def load_mission(path) -> Mission:
    """Read and check a mission CSV (format: missions/README.md)."""
    from propsched.schedule.mission import load_mission as load

    return load(path)


# ------------------------------------------------------------------------------ analyze
@dataclass
class Analysis:
    """BEM performance of one propeller at the given operating points (``analyze``)."""

    propeller: Propeller
    table: pd.DataFrame

    def to_dataframe(self) -> pd.DataFrame:
        """One row per operating point; the columns of ``analyze --out`` (rpm,
        velocity_mps, J, beta75_deg, pitch_offset_deg, thrust_N, power_kW, CT, CP, eta, ...,
        sections_outside_trusted_alpha and status: ``ok``, the BEM's case status, or
        ``stalled (k/S sections outside trusted alpha)``, :func:`propsched.analysis.
        stall_status`, or with ``thrust_N`` ``unreachable``: no blade angle within the range
        gives it, the blade-angle-dependent figures NaN)."""
        return self.table.copy()

    def write(self, out_dir, name: str = "performance.csv") -> list[Path]:
        """``out_dir/performance.csv``."""
        path = Path(out_dir) / name
        write_csv_atomic(path, self.table)
        return [path]


def analyze(propeller=None, *, rpm, velocity_mps=None, J=None, altitude_m: float = 0.0,
            beta75_deg=None, pitch_offset_deg=None, thrust_N: float | None = None,
            beta75_range_deg=None, tip_loss: bool = True,
            hub_loss: bool = True, config: RunConfig | None = None) -> Analysis:
    """The propeller (object, JSON path or None = bundled) at every combination of ``rpm``
    and the flight speeds ``velocity_mps`` [m/s] (or advance ratios ``J``), at blade
    angle(s) ``beta75_deg``, collective offset(s) ``pitch_offset_deg`` (default offset 0) or
    trimmed to ``thrust_N`` within ``beta75_range_deg`` (default: the propeller's operating
    block, else 0-75 deg; either end may be None) (the CLI's ``analyze``; numbers or
    sequences). ``config``: the physics (:class:`~propsched.config.RunConfig`; default the
    active one with the propeller's own Ncrit, :func:`_run_config`). Points out of the
    thrust's reach are rows of status ``unreachable`` (one InputWarning counts them); none
    within reach: a UserError naming what binds at the first."""
    prop = _propeller(propeller)
    with use(_run_config(config, prop)):
        table = performance_table(prop, _floats(rpm, "rpm"), **_sweep(
            prop, velocity_mps, J, altitude_m, beta75_deg, pitch_offset_deg, thrust_N,
            beta75_range_deg, tip_loss, hub_loss))
    return Analysis(prop, table)


def analyze_point(propeller=None, *, rpm: float, velocity_mps: float | None = None,
                  J: float | None = None, altitude_m: float = 0.0,
                  beta75_deg: float | None = None, pitch_offset_deg: float | None = None,
                  thrust_N: float | None = None, beta75_range_deg=None, tip_loss: bool = True,
                  hub_loss: bool = True, config: RunConfig | None = None) -> dict:
    """One operating point of :func:`analyze` (same arguments, one number each) as a dict
    of its table row (the columns of ``analyze --out``: ``thrust_N``, ``power_kW``, ``eta``,
    ``status``, ...), without building a table: for calling point after point. The
    propeller's BEM arrays are built once per propeller content, polar database and
    compressibility setting (:func:`propsched.analysis.prepared_rotor`); pass a
    :class:`Propeller` object (a path is read again on every call). ``config`` as
    :func:`analyze`. A thrust out of the point's reach is a UserError naming what binds
    (as :func:`analyze` with no point within reach), not an ``unreachable`` row."""
    prop = _propeller(propeller)
    with use(_run_config(config, prop)):
        columns, _ = performance_columns(prop, _floats(rpm, "rpm"), **_sweep(
            prop, velocity_mps, J, altitude_m, beta75_deg, pitch_offset_deg, thrust_N,
            beta75_range_deg, tip_loss, hub_loss))
    if columns["rpm"].size != 1:
        raise UserError("analyze_point takes one rpm, one speed and one blade setting; use "
                        "analyze for sweeps")
    return {c: columns[c].tolist()[0] for c in COLUMNS}  # Python numbers, bools, text


def _sweep(prop: Propeller, velocity_mps, J, altitude_m, beta75_deg, pitch_offset_deg,
           thrust_N, beta75_range_deg, tip_loss: bool, hub_loss: bool) -> dict:
    """The keyword arguments of :func:`propsched.analysis.performance_table` from those of
    :func:`analyze` (the blade-angle range resolved against the propeller's envelope)."""
    lo, hi = (None, None) if beta75_range_deg is None else beta75_range_deg
    lim = resolve(prop.operating, **{f"beta75_{end}_rad": None if v is None else math.radians(v)
                                     for end, v in (("min", lo), ("max", hi))})
    return {"velocity_mps": _floats(velocity_mps, "velocity_mps"), "J": _floats(J, "J"),
            "altitude_m": _number(altitude_m, "altitude_m"),
            "beta75_deg": _floats(beta75_deg, "beta75_deg"),
            "pitch_offset_deg": _floats(pitch_offset_deg, "pitch_offset_deg"),
            "thrust_N": None if thrust_N is None else _number(thrust_N, "thrust_N"),
            "beta75_range_deg": (math.degrees(lim.beta75_min_rad),
                                 math.degrees(lim.beta75_max_rad)),
            "loss": LossModel(tip=tip_loss, hub=hub_loss)}


def _floats(values, name: str) -> list[float] | None:
    """A number or a sequence of numbers as the list of floats the CLI's options give; a
    UserError naming the argument ``name`` for anything else."""
    if values is None:
        return None
    try:
        if isinstance(values, numbers.Real | str):
            return [float(values)]
        return [float(v) for v in values]
    except (TypeError, ValueError):
        raise UserError(f"{name} must be a number or a sequence of numbers, got {values!r}",
                        parameters=(name,), value=values) from None


def _number(value, name: str) -> float:
    """One number as a float; a UserError naming the argument ``name`` for anything else."""
    try:
        return float(value)
    except (TypeError, ValueError):
        raise UserError(f"{name} must be a number, got {value!r}", parameters=(name,),
                        value=value) from None


# ------------------------------------------------------------------------------ design
@dataclass
class DesignStudy:
    """A finished design study (``design``): its runs, merged Pareto front and the selected
    propeller (``study.propeller``, the CLI's design.json)."""

    settings: DesignSettings
    runs: list[RunResult]
    outputs: StudyOutputs
    wall_s: float

    @property
    def propeller(self) -> Propeller:
        return self.outputs.propeller

    @property
    def summary(self) -> dict:
        return self.outputs.summary

    def to_dataframe(self) -> pd.DataFrame:
        """The merged Pareto front: the rows and columns of pareto.csv (P_TOC_kW, P_Toff_kW,
        diameter_mm, blades, ...)."""
        front = self.outputs.front.copy()
        front.insert(0, "row", range(len(front)))
        return front

    def write(self, out_dir) -> list[Path]:
        """pareto.csv, evaluations.csv, hypervolume.csv, design.json, summary.json in
        ``out_dir``."""
        from propsched.design.outputs import write_outputs

        out = Path(out_dir)
        self.outputs = write_outputs(self.runs, out, pick=self.settings.pick,
                                     wall_seconds=self.wall_s, settings=self.settings)
        names = ("pareto.csv", "evaluations.csv", "hypervolume.csv", "design.json",
                 "summary.json")
        return [out / n for n in names if (out / n).is_file()]


def design_propeller(*, algorithms: Sequence[str] = ("nsga2", "agemoea", "smsemoa"),
                     seeds: int = 5, pop: int = 100, gen: int = 100, seed: int = 0,
                     workers: int = 1, scheduler: str | None = None, pick: str | None = None,
                     out=None, progress: bool = False,
                     config: RunConfig | None = None) -> DesignStudy:
    """Run the multi-objective design study (paper Eq. 1; the CLI's ``design``). With ``out``
    the checkpoints and output files stay in that folder (as the CLI's ``--out``, without
    figures); without it they live in a temporary folder that is removed afterwards.
    ``config``: the physics of the study (default: the active configuration); the written
    design.json records its Ncrit."""
    from propsched.design.outputs import DesignSettings, run_design, write_outputs

    settings = DesignSettings(algorithms=tuple(algorithms), seeds=seeds, pop=pop, gen=gen,
                              seed=seed, workers=workers, scheduler=scheduler, pick=pick)
    from propsched.design.requirements import load_requirements

    settings.check_pick(load_requirements(None).objective_names)  # before, not after, the runs
    with use(_run_config(config)), tempfile.TemporaryDirectory(prefix="propsched-design-") as tmp:
        folder = Path(out) if out is not None else Path(tmp)
        runs, wall = run_design(settings, folder, show_progress=progress)
        outputs = write_outputs(runs, folder, pick=pick, wall_seconds=wall, settings=settings)
    return DesignStudy(settings, runs, outputs, wall)


# ------------------------------------------------------------------------------ campbell
@dataclass
class CampbellRun:
    """Blade natural frequencies over rpm and the no-go bands (``campbell``)."""

    stations: BladeStations
    result: CampbellResult
    orders: list[int]
    margin: float
    operating_range: list[float] | None
    bands: list[NogoBand]
    crossings: list[Crossing]
    meta: dict
    #: where the operating range, the sweep's top rpm, the margin and the engine orders came
    #: from (``option``, ``propeller file``, ``built-in default``;
    #: :func:`propsched.envelope.resolve`)
    limits_source: dict = field(default_factory=dict)

    def to_dataframe(self) -> pd.DataFrame:
        """frequencies.csv: rpm and, per tracked mode, its frequency ``<mode>_Hz`` and
        tracking ``<mode>_mac``."""
        return self.result.to_frame()

    def write(self, out_dir) -> list[Path]:
        """frequencies.csv and nogo.json in ``out_dir``."""
        out = Path(out_dir)
        written = [self.result.to_csv(out / "frequencies.csv"), out / "nogo.json"]
        save_nogo(written[-1], self.bands, self.meta)
        return written


def campbell(propeller=None, *, rpm_max: float | None = None, rpm_step: float = 100.0,
             orders: str | Sequence[int] | None = None, margin: float | None = None,
             operating_range: Sequence[float] | str | None = None,
             elements: int | None = None, grading: float | None = None,
             properties: str = "stations", modes: int | None = None,
             material: Material | None = None,
             operating: Envelope | None = None) -> CampbellRun:
    """Campbell sweep of a blade and its no-go rpm bands (the CLI's ``campbell``).

    ``propeller``: a Propeller, a propeller JSON path, None (bundled) or
    :class:`~propsched.structure.stations.BladeStations` (e.g. from
    :func:`propsched.structure.stations.read_sections_csv`, or with a tip mass or precone
    from :func:`propsched.structure.stations.with_overrides`); ``material`` is the blade's
    when a propeller is given (default: its own, the JSON ``structure.material`` every
    designed propeller carries, else steel), or the one the given stations were built with
    (recorded in nogo.json). ``orders`` as the CLI's text ("1,2,3,4,B,2B", B = blade count)
    or integers; ``margin`` relative (0.02 = 2 %); both left None come from the propeller's
    operating block (``campbell_orders``, ``campbell_margin``: a designed propeller carries
    its requirements'), else 1,2,3,4,B,2B and 2 %; ``operating_range`` [rpm] keeps the bands
    intersecting it ("all": every band); ``modes`` tracks the lowest N modes instead of every
    mode below the highest engine order. ``operating_range`` and ``rpm_max`` left None come
    from the propeller's operating block (``campbell_rpm``, else ``rpm``; the sweep reaches
    at least its highest rpm), else every band over a sweep to 3000 rpm: the rule of the CLI
    (:func:`propsched.envelope.resolve`; ``limits_source`` says which applied). ``operating``:
    the operating block to use instead of the propeller's (e.g. with BladeStations made from
    a propeller). The beam mesh is refined until the tracked frequencies move by less than
    0.3 % (:func:`propsched.structure.campbell.converged_model`; reported in nogo.json
    ``mesh_convergence``) unless ``elements`` or ``grading`` fix it."""
    envelope = operating
    # imported here: the blade dynamics load scipy.interpolate/.optimize (~0.5 s), which
    # a schedule with a nogo file (or the main job's parent process) does not need
    from propsched.structure.campbell import blade_stations, rpm_grid, sweep_blade
    from propsched.structure.resonance import (
        check_margin,
        check_orders,
        check_range,
        find_crossings,
        find_nogo_bands,
        parse_orders,
    )

    if isinstance(propeller, BladeStations):
        st = propeller
    else:  # default: the propeller's own material (design.json structure), else steel
        prop = _propeller(propeller)
        envelope = operating if operating is not None else prop.operating
        st = blade_stations(prop, material)
    given_orders = orders if orders is None or isinstance(orders, str) else \
        ",".join(map(str, orders))  # integers given: their text, for where they came from
    lim = resolve(envelope, campbell_range=operating_range, campbell_rpm_max=rpm_max,
                  campbell_margin=margin, campbell_orders=given_orders)
    operating_range, rpm_max = lim.campbell_range, lim.campbell_rpm_max
    margin, orders = lim.campbell_margin, lim.campbell_orders if orders is None else orders
    eos = (parse_orders(orders, st.blades) if isinstance(orders, str)
           else check_orders(orders))
    op = check_range(None if operating_range is None else list(operating_range))
    check_margin(margin)
    result = sweep_blade(st, rpm_grid(rpm_max, rpm_step), max(eos), margin, modes,
                         elements, properties, grading)
    mesh = result.info["mesh"]
    meta = {"propeller": st.name, "margin": margin, "operating_range_rpm": op,
            "engine_orders": eos, "blades": st.blades,
            "rpm_sweep": [float(result.rpm[0]), float(result.rpm[-1]), float(rpm_step)],
            "n_elements": mesh["elements"], "element_grading": grading,
            "mesh_convergence": mesh,
            "property_variation": properties, "modes": result.mode_names,
            "torsion": result.model.torsion, "precone_deg": math.degrees(st.precone_rad),
            "tip_mass": None if st.tip is None else vars(st.tip),
            "limits_source": {"operating_range_rpm": lim.source["campbell_range"],
                              "rpm_max": lim.source["campbell_rpm_max"],
                              "margin": lim.source["campbell_margin"],
                              "engine_orders": lim.source["campbell_orders"]}}
    if "shank" in st.meta:
        meta["shank"] = st.meta["shank"]
    if material is not None:
        meta["material"] = {"name": material.name, "E_Pa": material.E_Pa,
                            "rho_kgpm3": material.rho_kgpm3}
    elif "material" in st.meta:  # the stations' own (a propeller's structure block)
        meta["material"] = {k: st.meta[k] for k in ("material", "E_Pa", "rho_kgpm3")}
    return CampbellRun(st, result, eos, margin, op, find_nogo_bands(result, eos, margin, op),
                       find_crossings(result, eos), meta,
                       {k: lim.source[k] for k in ("campbell_range", "campbell_rpm_max",
                                                   "campbell_margin", "campbell_orders")})


# ------------------------------------------------------------------------------ schedule
def _bands(bands, prop: Propeller, limits: Limits,
           band_source: str | None = None) -> tuple[list[Band], str]:
    """Scheduler bands and their source text from what :func:`schedule_mission` accepts
    (``band_source``: the text of given bands)."""
    from propsched.schedule.branch import Band, bands_from_nogo, load_bands

    if bands is None or isinstance(bands, str | Path):
        spec = "none" if bands is None else str(bands)
        return load_bands(spec, prop, None, rpm_range=(limits.rpm_min, limits.rpm_max))
    if isinstance(bands, CampbellRun):
        return bands_from_nogo(bands.bands), f"campbell of {bands.stations.name}"
    items = list(bands) if hasattr(bands, "__iter__") else [bands]
    if all(isinstance(b, Band) for b in items):
        return items, band_source or "given"
    if all(isinstance(b, NogoBand) for b in items):
        return bands_from_nogo(items), band_source or "given (load_nogo)"
    raise UserError("bands must be 'auto', 'none', a nogo.json path, the list load_nogo "
                    "returns, or a CampbellRun", parameters=("bands",), value=bands)


def schedule_mission(mission, propeller=None, *, bands="auto", band_source: str | None = None,
                     mode: str | None = None,
                     limits: Limits | None = None, rpm_range=None, beta75_range_deg=None,
                     tip_mach_max: float | None = None, baselines: Sequence[str] = (),
                     levels: str | None = None, reference_rpm: float | None = None,
                     past_tip_mach: bool = False, diagnostics: bool = True,
                     progress: bool = False, powertrain=None,
                     objective: str = "shaft",
                     config: RunConfig | None = None,
                     diagnostics_ahead: bool = False) -> ScheduleResult:
    """Minimum-energy rpm and pitch schedule of ``mission`` (a Mission or a mission CSV
    path) for ``propeller`` (object, JSON path or None = bundled): the CLI's ``schedule``.

    ``bands``: "auto" (the propeller's own Campbell analysis, as ``--nogo auto``), "none" /
    None, a nogo.json path, what :func:`load_nogo` returns, a list of scheduler bands
    (:class:`propsched.schedule.branch.Band`), or a :class:`CampbellRun`; ``band_source``:
    where a given list came from (summary.json ``nogo.source``; default "given").
    ``mode``: "multi", "three" or "both"; None (default) as the CLI's: "both" unless
    ``baselines`` are given without "optimal" (then "multi"); "multi" with an "optimal"
    baseline is "both" (:func:`propsched.schedule.baselines.schedule_modes`). Limits, as
    the CLI: ``rpm_range`` (LO, HI) [rpm], ``beta75_range_deg`` (LO, HI) [deg] (either end
    may be None) and ``tip_mach_max`` where given, else the propeller's operating block, else
    the built-in defaults (800-3000 rpm, 0-75 deg, 0.8;
    :func:`propsched.schedule.limits.limits_for`); or every limit at once as
    ``limits`` (:class:`Limits`, SI: rpm, rad; taken as given). The result's
    ``limits.source`` says where each came from. ``baselines``: the CLI's ``--baseline`` specs
    ("optimal" = the three mode, "levels[=SPEC]", "given[=FILE.csv]"), ``levels`` its
    ``--levels`` SPEC (adds a levels baseline), ``reference_rpm``, ``past_tip_mach`` and
    ``diagnostics`` its ``--reference-rpm``, ``--baseline-past-tip-mach`` and (off)
    ``--no-diagnostics``. The result's ``to_dataframe(name)`` is schedule_<name>.csv
    (``multi``, ``three``, each baseline's name, e.g. ``levels``) and ``write(out_dir)``
    writes the CSVs and summary.json; each CSV row's ``source`` names the stages that decided
    it (:mod:`propsched.schedule.run`). ``powertrain`` (a
    :class:`propsched.powertrain.Powertrain`, a TOML path or a bundled name) and ``objective``
    ("shaft", "fuel", "electric") are the CLI's ``--powertrain`` and ``--objective``
    (docs/guide/powertrain.md). ``config``: the physics (:class:`~propsched.config.RunConfig`;
    default the active one with the propeller's own Ncrit, as :func:`analyze`; the result's
    summary records it). ``diagnostics_ahead``: without ``diagnostics``, the caller will call
    :func:`propsched.schedule.diagnostics.diagnose` on the result (as the CLI does, beside its
    figures); with both modes at once (``configure(parallel_modes=True)``) the power map is
    then computed while the 3-speed mode runs."""
    from propsched.schedule import run as schedule_run
    from propsched.schedule.baselines import build_baselines, schedule_modes
    from propsched.schedule.mission import Mission, load_mission

    mode, specs = schedule_modes(mode, baselines, levels)
    mission = mission if isinstance(mission, Mission) else load_mission(mission)
    prop = _propeller(propeller)
    limits = _limits(prop, limits, rpm_range, beta75_range_deg, tip_mach_max)
    fixed = build_baselines(specs, mission, levels=levels, reference_rpm=reference_rpm,
                            past_tip_mach=past_tip_mach)
    if powertrain is not None and not hasattr(powertrain, "consumption"):
        from propsched.powertrain import load_powertrain

        powertrain = load_powertrain(powertrain)
    band_list, source = _bands(bands, prop, limits, band_source)
    with use(_run_config(config, prop)):
        return schedule_run.solve_mission(mission, prop, limits, mode=mode, bands=band_list,
                                          band_source=source, progress=progress,
                                          baselines=fixed, diagnostics=diagnostics,
                                          powertrain=powertrain, objective=objective,
                                          diagnostics_ahead=diagnostics_ahead)


def _limits(prop: Propeller, limits, rpm_range, beta75_range_deg, tip_mach_max) -> Limits:
    """:func:`schedule_mission`'s limits: ``limits`` as given (every field an option unless
    it records its sources), else the overrides given on the propeller's operating block
    (:func:`propsched.schedule.limits.limits_for`)."""
    from propsched.schedule.limits import limits_for

    if limits is not None:
        if any(v is not None for v in (rpm_range, beta75_range_deg, tip_mach_max)):
            raise UserError("give either limits=Limits(...) or rpm_range / beta75_range_deg / "
                            "tip_mach_max, not both", parameters=("limits",))
        if limits.source:  # made by limits_for: keep where each limit came from
            return limits
        return limits_for(prop.operating, rpm_min=limits.rpm_min, rpm_max=limits.rpm_max,
                          beta75_min_rad=limits.beta75_min_rad,
                          beta75_max_rad=limits.beta75_max_rad,
                          tip_mach_max=limits.tip_mach_max, max_rpm_step=limits.max_rpm_step,
                          max_pitch_step_rad=limits.max_pitch_step_rad)
    rpm = (None, None) if rpm_range is None else tuple(rpm_range)
    beta = (None, None) if beta75_range_deg is None else tuple(beta75_range_deg)
    if len(rpm) != 2 or len(beta) != 2:
        raise UserError("rpm_range and beta75_range_deg must be (LOW, HIGH) pairs",
                        parameters=("rpm_range", "beta75_range_deg"))
    return limits_for(prop.operating, rpm_min=rpm[0], rpm_max=rpm[1],
                      beta75_min_rad=None if beta[0] is None else math.radians(beta[0]),
                      beta75_max_rad=None if beta[1] is None else math.radians(beta[1]),
                      tip_mach_max=tip_mach_max)


# ------------------------------------------------------------------------------ figures
def write_figures(result, out_dir, *, zoom: Sequence[float] = (350.0, 750.0)) -> list[Path]:
    """The CLI's figures of a :class:`DesignStudy` (fig05-fig12 and exploration.csv, the
    design-variable sweep they show), :class:`CampbellRun`
    (campbell.png and campbell_zoom.png over the rpm window ``zoom``) or
    :class:`ScheduleResult` (fig13-fig24, each baseline's fig17, fig_power_map) in
    ``out_dir``, next to what ``write`` wrote."""
    out = Path(out_dir)
    # matplotlib is imported only when drawing
    if isinstance(result, DesignStudy):
        from propsched.design.plots import all_figures

        all_figures(out, result.outputs)  # also writes exploration.csv, its sweep
        return sorted(out.glob("fig*.png"))
    if isinstance(result, CampbellRun):
        from propsched.structure.plots import plot_campbell

        title = f"Campbell diagram: {result.stations.name}"
        written = []
        for name, window, text in (("campbell.png", None, title),
                                   ("campbell_zoom.png", list(zoom),
                                    f"{title} ({zoom[0]:g}-{zoom[1]:g} rpm)")):
            plot_campbell(result.result, result.orders, result.bands, out / name,
                          crossings=result.crossings, rpm_range=window, title=text,
                          operating_range=result.operating_range)
            written.append(out / name)
        return written
    from propsched.schedule.result import ScheduleResult

    if isinstance(result, ScheduleResult):
        from propsched.schedule.plots import plot_all

        return plot_all(result, out)
    raise UserError(f"no figures for a {type(result).__name__}; give a DesignStudy, "
                    "CampbellRun or ScheduleResult")
