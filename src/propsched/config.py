"""The physics choices of a run as one explicit, immutable configuration.

:class:`RunConfig` names the polar database, the transition setting (Ncrit) the database was
built for, the compressibility model and how the section Reynolds number is chosen. Library
code reads the active configuration with :func:`current`; it is set for a whole process by
:func:`set_process_config` (the commands layer, worker initialisers) or for a block of code by
``with use(config):`` (a :mod:`contextvars` variable, so concurrent callers in one process do
not see each other's choice). Only the commands layer reads the environment
(:func:`from_environment` takes the mapping it is given).

Caches that depend on these choices key on :func:`propsched.polars.config_key`.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass, replace

from propsched.errors import UserError

#: compressibility models (:mod:`propsched.compressibility`); "off" gives Mach-0 polars
COMPRESSIBILITY_MODELS = ("karman-tsien", "prandtl-glauert", "off")
#: how the Reynolds number of a blade element is chosen: "flight" = chord x relative speed /
#: kinematic viscosity at the flight condition (default); "station" = the paper's fixed
#: ``re`` of each airfoil station in the propeller file, whatever the flight condition
REYNOLDS_MODES = ("flight", "station")

#: environment variables the commands layer maps onto a RunConfig (worker processes inherit them)
DATABASE_ENV = "PROPSCHED_POLARS"
COMPRESSIBILITY_ENV = "PROPSCHED_COMPRESSIBILITY"
NCRIT_ENV = "PROPSCHED_NCRIT"
REYNOLDS_ENV = "PROPSCHED_REYNOLDS"
#: set (not "0"): the NLP's section functions run on CasADi's virtual machine, not compiled C
NO_JIT_ENV = "PROPSCHED_NO_JIT"
#: set (not "0"): every NLP solve first checks its derivatives against finite differences
CHECK_DERIVATIVES_ENV = "PROPSCHED_CHECK_DERIVATIVES"
#: the C compiler and the cache base directory (the usual variables, read by the commands
#: layer like the PROPSCHED_* ones)
COMPILER_ENV = "CC"
CACHE_HOME_ENV = "XDG_CACHE_HOME"


@dataclass(frozen=True)
class RunConfig:
    """Physics choices of a run (see the module docstring).

    ``polars``: a polar database file (None: the bundled one for ``ncrit``); ``ncrit``: the
    e^N transition setting of the bundled database to use (None: the default, Ncrit 6,
    "propeller-like", chosen from the measured-propeller comparison; 9: XFOIL's
    low-turbulence tunnel; both ship, :data:`propsched.polars.BUNDLED_NCRITS`);
    ``compressibility``: one of :data:`COMPRESSIBILITY_MODELS`; ``reynolds``: one of
    :data:`REYNOLDS_MODES`.

    Numerics and resources of the mission NLP (results do not depend on them): ``jit``
    compiles its section functions to C (:mod:`propsched.schedule.sections`) with
    ``c_compiler`` (None: ``cc``/``gcc`` on the PATH), cached under ``cache_home`` (None:
    ``~/.cache``); ``check_derivatives`` compares its derivatives with finite differences
    before every solve (a debug aid, slow)."""

    polars: str | None = None
    ncrit: float | None = None
    compressibility: str = "karman-tsien"
    reynolds: str = "flight"
    jit: bool = True
    check_derivatives: bool = False
    c_compiler: str | None = None
    cache_home: str | None = None

    def __post_init__(self):
        if self.compressibility not in COMPRESSIBILITY_MODELS:
            raise UserError(f"compressibility must be one of {', '.join(COMPRESSIBILITY_MODELS)}"
                            f", got {self.compressibility!r}")
        if self.reynolds not in REYNOLDS_MODES:
            raise UserError(f"reynolds must be one of {', '.join(REYNOLDS_MODES)}, got "
                            f"{self.reynolds!r}")
        if self.ncrit is not None and not (math.isfinite(self.ncrit) and 0 < self.ncrit <= 14):
            raise UserError(f"ncrit must lie in (0, 14], got {self.ncrit!r}")

    @property
    def compressible(self) -> bool:
        return self.compressibility != "off"

    def replace(self, **changes) -> RunConfig:
        return replace(self, **changes)


#: the paper's physics: Mach-0 polars at each station's fixed Reynolds number, from the
#: Ncrit-9 database the bundled propeller (``paper_propeller.json``) was designed with
PAPER = RunConfig(compressibility="off", reynolds="station", ncrit=9.0)

_PROCESS = [RunConfig()]
_CURRENT: ContextVar[RunConfig | None] = ContextVar("propsched_run_config", default=None)


def current() -> RunConfig:
    """The active configuration: the innermost :func:`use`, else the process one."""
    found = _CURRENT.get()
    return found if found is not None else _PROCESS[0]


def process_config() -> RunConfig:
    """The configuration of this process (what :func:`current` gives outside any
    :func:`use`)."""
    return _PROCESS[0]


#: the environment variables :func:`to_environment` writes
ENV_NAMES = (DATABASE_ENV, COMPRESSIBILITY_ENV, NCRIT_ENV, REYNOLDS_ENV, NO_JIT_ENV,
             CHECK_DERIVATIVES_ENV)


def set_process_config(config: RunConfig) -> None:
    """Make ``config`` the configuration of this process (threads included)."""
    if not isinstance(config, RunConfig):
        raise TypeError("set_process_config takes a RunConfig")
    _PROCESS[0] = config


@contextmanager
def use(config: RunConfig) -> Iterator[RunConfig]:
    """``with use(config):`` runs the block under ``config`` (this context only)."""
    token = _CURRENT.set(config)
    try:
        yield config
    finally:
        _CURRENT.reset(token)


def from_environment(environ: Mapping[str, str], base: RunConfig | None = None) -> RunConfig:
    """``base`` (default :class:`RunConfig`) with the ``PROPSCHED_*`` variables of ``environ``
    applied; a UserError naming the variable on a bad value. An empty (or blank) variable
    counts as unset, as ``$PROPSCHED_THREADS`` does (``PROPSCHED_X= propsched ...``)."""
    cfg = base if base is not None else RunConfig()
    changes: dict = {}
    if environ.get(DATABASE_ENV):
        changes["polars"] = environ[DATABASE_ENV]
    value = environ.get(COMPRESSIBILITY_ENV, "").strip().lower()
    if value:
        model = {"on": "karman-tsien"}.get(value, value)
        if model not in COMPRESSIBILITY_MODELS:
            raise UserError(f"${COMPRESSIBILITY_ENV} must be on, off or one of "
                            f"{', '.join(COMPRESSIBILITY_MODELS)}, got {value!r}")
        changes["compressibility"] = model
    value = environ.get(NCRIT_ENV, "").strip()
    if value:
        try:
            changes["ncrit"] = float(value)
        except ValueError:
            raise UserError(f"${NCRIT_ENV} must be a number, got {value!r}") from None
    value = environ.get(REYNOLDS_ENV, "").strip().lower()
    if value:
        changes["reynolds"] = value
    for name, field, when_set in ((NO_JIT_ENV, "jit", False),
                                  (CHECK_DERIVATIVES_ENV, "check_derivatives", True)):
        if environ.get(name, "").strip() not in ("", "0"):
            changes[field] = when_set
    for name, field in ((COMPILER_ENV, "c_compiler"), (CACHE_HOME_ENV, "cache_home")):
        if environ.get(name, "").strip():
            changes[field] = environ[name]
    try:
        return cfg.replace(**changes)
    except UserError as exc:
        raise UserError(f"environment: {exc}") from None


#: the BEM thread count (not physics: a process setting, :func:`propsched.runtime.set_bem_threads`)
THREADS_ENV = "PROPSCHED_THREADS"
#: most BEM threads the environment may ask for (beyond it, a typo)
MAX_THREADS = 1024


def threads_from_environment(environ: Mapping[str, str]) -> int | None:
    """The BEM thread count ``$PROPSCHED_THREADS`` of ``environ`` (None: unset or blank); a
    UserError naming the variable on a bad value."""
    text = environ.get(THREADS_ENV, "").strip()
    if not text:
        return None
    try:
        n = int(text)
    except ValueError:
        n = 0
    if not 1 <= n <= MAX_THREADS:
        raise UserError(f"${THREADS_ENV}={text[:20]!r}: give a whole number of threads "
                        f"1 .. {MAX_THREADS} (1 = no threading), or unset it")
    return n


def to_environment(config: RunConfig) -> dict[str, str]:
    """The ``PROPSCHED_*`` variables that reproduce ``config`` in a child process."""
    env = {COMPRESSIBILITY_ENV: config.compressibility, REYNOLDS_ENV: config.reynolds}
    if config.polars is not None:
        env[DATABASE_ENV] = str(config.polars)
    if config.ncrit is not None:
        env[NCRIT_ENV] = repr(config.ncrit)
    if not config.jit:
        env[NO_JIT_ENV] = "1"
    if config.check_derivatives:
        env[CHECK_DERIVATIVES_ENV] = "1"
    for name, value in ((COMPILER_ENV, config.c_compiler), (CACHE_HOME_ENV, config.cache_home)):
        if value is not None:
            env[name] = value
    return env
