"""Figures of a schedule run, numbered like the paper's (Oliveira et al. 2025, Figs. 13-20, 23,
24): mission altitude, velocity and thrust; rpm of both modes; per-step power economy; eta;
CT and CP; blade angle at 75 % radius; rpm with the no-go bands shaded; economy with bands."""

from __future__ import annotations

from functools import partial
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from PIL import Image

from propsched.io import atomic_path

MULTI = {"color": "tab:blue", "marker": ".", "lw": 1.2, "ms": 4}
MULTI_FREE = {"color": "tab:blue", "ls": "--", "lw": 0.9, "alpha": 0.7}
THREE = {"color": "tab:orange", "lw": 1.2, "marker": ".", "ms": 3}

#: resolution of the figure files [dots per inch]
DPI = 110
#: zlib level of the PNG files: 3 compresses the RGB figures smaller than matplotlib's RGBA
#: at its level 6 and in half the time (a 880 x 462 figure: 44 KiB in 9 ms vs 46 KiB in 19 ms)
PNG_COMPRESS_LEVEL = 3


#: x label of the per-step figures (the dotted lines are drawn by :func:`_phase_marks`)
STEP_LABEL = "mission step (dotted lines: phase changes)"


def _figure(title, ylabel, xlabel=STEP_LABEL):
    fig, ax = plt.subplots(figsize=(8.0, 4.2), dpi=DPI)
    ax.set_title(title, fontsize=11, pad=22)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    _grid(ax)
    return fig, ax


def _grid(ax):
    """Horizontal grid only: vertical grid lines would read as more phase dividers."""
    ax.grid(True, axis="y", alpha=0.3)


def _phase_marks(ax, mission, labels: bool = True):
    """A dotted vertical line at each phase change and every phase's name above the axes
    (every phase, one-step ones such as takeoff included; a name that would run into the
    previous one goes on a second row)."""
    ph = mission.phase
    starts = [0] + [i for i in range(1, ph.size) if ph[i] != ph[i - 1]]
    trans = ax.get_xaxis_transform()  # x in data, y in axes fraction
    x0, x1 = ax.get_xlim()
    fig_w = ax.get_figure().get_size_inches()[0] * ax.get_position().width
    last_end = {0: -np.inf, 1: -np.inf}  # right end of the last label per row [axes frac.]
    for k, i in enumerate(starts):
        if i > 0:
            ax.axvline(mission.step[i] - 0.5, color="0.45", lw=0.7, ls=":")
        if not labels:
            continue
        end = starts[k + 1] if k + 1 < len(starts) else ph.size
        x = 0.5 * (mission.step[i] + mission.step[end - 1])
        text = ph[i].replace("_", " ")
        half = 0.5 * len(text) * 7 * 0.55 / 72 / fig_w  # half width at 7 pt [axes fraction]
        centre = (x - x0) / (x1 - x0)
        row = 0 if centre - half > last_end[0] + 0.005 else 1
        last_end[row] = centre + half
        ax.text(x, 1.005 + 0.045 * row, text, transform=trans, ha="center", va="bottom",
                fontsize=7, color="0.3", clip_on=False)


def _save(fig, path: Path) -> Path:
    """Lay ``fig`` (made at :data:`DPI`) out (``tight_layout``), draw it once and write it
    to ``path`` as an RGB PNG: the pixels ``fig.savefig(path)`` writes, without its alpha
    channel (the figures are opaque, every alpha 255) and so less to compress. Laid out and
    drawn at one dpi, every text is measured once (matplotlib caches the metrics per dpi)."""
    fig.tight_layout()
    fig.set_layout_engine(None)  # laid out: the draw below is the only one
    canvas = fig.canvas
    canvas.draw()
    rgba = Image.fromarray(np.asarray(canvas.buffer_rgba()))  # (height, width, 4) uint8
    with atomic_path(path) as tmp:
        rgba.convert("RGB").save(tmp, format="png", dpi=(DPI, DPI),
                                 compress_level=PNG_COMPRESS_LEVEL)
    plt.close(fig)
    return path


def _bars(ax, x, heights, width: float = 0.8):
    """Bars from 0 to ``heights`` at ``x``, green below 0 and red above: the pixels of
    ``ax.bar(x, heights, width, color=...)`` drawn as one PolyCollection (one artist instead
    of one Rectangle per step: ~40 ms less per 100-step figure)."""
    from matplotlib.collections import PolyCollection

    x0 = x - 0.5 * width
    x1 = x0 + width  # as the Rectangle of ax.bar (same data limits to the last bit)
    base = np.zeros_like(heights)
    corners = np.stack([np.c_[x0, base], np.c_[x0, heights], np.c_[x1, heights],
                        np.c_[x1, base]], axis=1)
    bars = PolyCollection(corners, facecolors=np.where(heights < 0, "tab:green", "tab:red"),
                          edgecolors="face", linewidths=0)
    bars.sticky_edges.y.append(0.0)  # as ax.bar: no autoscale margin below the base
    ax.add_collection(bars)
    ax.autoscale_view()


def _shade_bands(ax, bands):
    lo, hi = ax.get_ylim()
    trans = ax.get_yaxis_transform()  # x in axes fraction, y in data
    for k, b in enumerate(bands):
        ax.axhspan(b.rpm_min, b.rpm_max, color="tab:red", alpha=0.15, lw=0,
                   label="no-go band" if k == 0 else None)
        mid = 0.5 * (b.rpm_min + b.rpm_max)
        if lo < mid < hi:
            ax.text(1.005, mid, f"no-go {k + 1}", transform=trans, va="center", ha="left",
                    fontsize=7, color="tab:red", clip_on=False)


def plot_all(result, out_dir) -> list[Path]:
    """Write every figure available for ``result`` (a ScheduleResult); returns the paths:
    :func:`figure_jobs` and :func:`power_map_figure`."""
    out = Path(out_dir)
    return [*(draw(out) for draw in figure_jobs(result)), *power_map_figure(result, out)]


#: Figs. 13-15: (number, mission attribute, axis label, scale of the values)
MISSION_FIGURES = ((13, "altitude_m", "altitude [m]", 1.0),
                   (14, "velocity_mps", "velocity [m/s]", 1.0),
                   (15, "thrust_N", "thrust per engine [kN]", 1e-3))


def figure_jobs(result) -> list:
    """Every figure of ``result`` but the power map, in :func:`plot_all`'s order, as
    functions ``draw(out_dir) -> Path``: :func:`mission_figure_jobs` and
    :func:`schedule_figure_jobs`. Each is independent of the others, so any process may draw
    any of them."""
    return [*mission_figure_jobs(result.mission), *schedule_figure_jobs(result)]


def mission_figure_jobs(mission) -> list:
    """Figs. 13-15 (altitude, velocity, thrust: the mission alone, no schedule needed)."""
    return [partial(_mission_figure, mission, *spec) for spec in MISSION_FIGURES]


def schedule_figure_jobs(result) -> list:
    """Figs. 16, 17 and 24 (with both modes), each baseline's power economy, 18, 19, 20, 23."""
    jobs = [partial(_rpm_figure, result)]
    comp = result.comparison()
    if comp:
        jobs += [partial(_economy_figure, result, comp, 17), partial(_economy_figure, result,
                                                                     comp, 24)]
    jobs += [partial(_baseline_economy_figure, result, name, c)
             for name, c in result.baseline_comparisons().items()]
    jobs += [partial(f, result) for f in (_eta_figure, _ct_cp_figure, _beta75_figure,
                                          _rpm_nogo_figure)]
    return jobs


def _mission_figure(m, num, key, label, scale, out: Path) -> Path:
    fig, ax = _figure(f"Fig. {num}: mission {label.split(' [')[0]}", label)
    ax.plot(m.step, getattr(m, key) * scale, "k.-", lw=1.0, ms=3)
    _phase_marks(ax, m)
    return _save(fig, out / f"fig{num}_{key.split('_')[0]}.png")


def _both(ax, result, attr, scale=1.0, free=True, final=False):
    """The multi (``final``: with bands, and relaxed dashed; else the relaxed when ``free``)
    and 3-speed schedules' ``attr`` per step."""
    s = result.mission.step
    multi, three = result.modes.get("multi"), result.modes.get("three")
    if multi is not None:
        t_free, t_fin = multi.table_relaxed, multi.table
        if final:
            ax.plot(s, getattr(t_fin, attr) * scale,
                    label="multi-rpm (no-go bands)" if result.bands else "multi-rpm", **MULTI)
            if result.bands:
                ax.plot(s, getattr(t_free, attr) * scale, label="multi-rpm (no bands)",
                        **MULTI_FREE)
        elif free:
            ax.plot(s, getattr(t_free, attr) * scale, label="multi-rpm", **MULTI)
    if three is not None:
        ax.plot(s, getattr(three.table, attr) * scale, label="3-speed", **THREE)


def _rpm_figure(result, out: Path) -> Path:
    m = result.mission
    fig, ax = _figure("Fig. 16: propeller rotational speed", "rpm")
    _both(ax, result, "rpm")
    for (name, fo), colour in zip(result.baselines.items(), SCHEDULE_COLOURS[2:], strict=False):
        ax.plot(m.step, fo.table.rpm, color=colour, lw=1.0, label=f"baseline {name}")
    ax.legend(fontsize=8)
    _phase_marks(ax, m)
    return _save(fig, out / "fig16_rpm.png")


#: Figs. 17 and 24: (comparison key of the per-step difference, of the saving, title)
ECONOMY_FIGURES = {
    17: ("per_step_difference_unconstrained_percent", "energy_saving_unconstrained_percent",
         "Fig. 17: power difference multi-rpm vs 3-speed"),
    24: ("per_step_difference_constrained_percent", "energy_saving_constrained_percent",
         "Fig. 24: power difference, no-go bands enforced")}


def _economy_figure(result, comp, num, out: Path) -> Path:
    key, e_key, title = ECONOMY_FIGURES[num]
    m = result.mission
    fig, ax = _figure(title, "(P_multi - P_3) / P_3 [%]")
    _bars(ax, m.step, comp[key])
    ax.axhline(0.0, color="k", lw=0.6)
    # in the title, where no bar can run into it
    ax.set_title(f"{title}\nmission energy saving {comp[e_key]:.2f} % (Eq. 22); "
                 "green: multi-rpm needs less power", fontsize=10, pad=22)
    _phase_marks(ax, m)
    return _save(fig, out / f"fig{num}_power_economy{'_nogo' if num == 24 else ''}.png")


def _baseline_economy_figure(result, name, c, out: Path) -> Path:
    m = result.mission
    fig, ax = _figure(f"Power difference multi-rpm vs baseline {name}",
                      f"(P_multi - P_{name}) / P_{name} [%]")
    _bars(ax, m.step, c["per_step_difference_constrained_percent"])
    ax.axhline(0.0, color="k", lw=0.6)
    ax.text(0.01, 0.03, f"mission energy saving {c['energy_saving_constrained_percent']:.2f}"
            f" % (Eq. 22); {result.baselines[name].baseline.describe()}",
            transform=ax.transAxes, fontsize=8)
    _phase_marks(ax, m)
    return _save(fig, out / f"fig17_power_economy_{name}.png")


def _eta_figure(result, out: Path) -> Path:
    fig, ax = _figure("Fig. 18: propeller efficiency", "eta")
    _both(ax, result, "eta", final=True)
    ax.legend(fontsize=8)
    _phase_marks(ax, result.mission)
    return _save(fig, out / "fig18_eta.png")


def _ct_cp_figure(result, out: Path) -> Path:
    fig, axes = plt.subplots(2, 1, figsize=(8.0, 6.0), sharex=True, dpi=DPI)
    for ax, attr, name in ((axes[0], "CT", "thrust coefficient CT"),
                           (axes[1], "CP", "power coefficient CP")):
        _grid(ax)
        ax.set_ylabel(name)
        _both(ax, result, attr, final=True)
    axes[0].set_title("Fig. 19: thrust and power coefficients", fontsize=11, pad=22)
    axes[0].legend(fontsize=8)
    axes[1].set_xlabel(STEP_LABEL)
    fig.tight_layout()  # final axes positions before the phase names are placed
    _phase_marks(axes[0], result.mission)
    _phase_marks(axes[1], result.mission, labels=False)
    return _save(fig, out / "fig19_ct_cp.png")


def _beta75_figure(result, out: Path) -> Path:
    fig, ax = _figure("Fig. 20: blade angle at 75 % radius", "beta_75 [deg]")
    _both(ax, result, "beta75", scale=180.0 / np.pi, final=True)
    ax.legend(fontsize=8)
    _phase_marks(ax, result.mission)
    return _save(fig, out / "fig20_beta75.png")


def _rpm_nogo_figure(result, out: Path) -> Path:
    multi, three = result.modes.get("multi"), result.modes.get("three")
    fig, ax = _figure("Fig. 23: rotational speed with the no-go bands", "rpm")
    _both(ax, result, "rpm", final=True)
    lo = min(np.min(multi.table.rpm) if multi else np.inf, np.min(three.table.rpm) if three
             else np.inf)
    hi = max(np.max(multi.table.rpm) if multi else -np.inf, np.max(three.table.rpm) if three
             else -np.inf)
    for b in result.bands:  # show the bands near the operating range
        if b.rpm_max > lo - 0.25 * (hi - lo) and b.rpm_min < hi + 0.25 * (hi - lo):
            lo, hi = min(lo, b.rpm_min), max(hi, b.rpm_max)
    pad = 0.06 * (hi - lo + 1.0)
    ax.set_ylim(lo - pad, hi + pad)
    _shade_bands(ax, result.bands)
    ax.legend(fontsize=8, loc="best")
    _phase_marks(ax, result.mission)
    return _save(fig, out / "fig23_rpm_nogo.png")


def power_map_figure(result, out_dir) -> list[Path]:
    """The power map of ``result`` (:func:`plot_power_map`) with every schedule on it; none
    without diagnostics."""
    if result.power_map is None:
        return []
    pm, dg = result.power_map, result.diagnostics
    multi = result.modes.get("multi")
    extra = multi.table_relaxed.power[pm.steps] if multi is not None else None
    flat = {f"{k.split('_')[1][:-3]} %": np.asarray(dg[k], dtype=float).T
            for k in ("within_1pct_rpm", "within_3pct_rpm")}
    names = {"multi": "multi-rpm", "multi (no bands)": "multi-rpm (no bands)",
             "three": "3-speed optimal"}
    drawn = {names.get(k, f"baseline {k}"): v
             for k, v in result.schedules_rpm(with_relaxed=True).items()}
    return [plot_power_map(result.mission, pm, pm.penalty_percent(extra), drawn, result.bands,
                           Path(out_dir) / "fig_power_map.png", flat)]


#: Colours of the schedules (multi, 3-speed, then the fixed baselines).
SCHEDULE_COLOURS = ("tab:blue", "tab:orange", "tab:red", "tab:purple", "tab:brown",
                    "tab:pink", "tab:olive", "tab:cyan")
MULTI_LINE = {"color": "tab:blue", "lw": 1.5}
THREE_LINE = {"color": "tab:orange", "lw": 1.3}
#: Upper end of the power-map colour scale [% over the step optimum].
MAP_PENALTY_MAX = 10.0


def plot_power_map(mission, pm, penalty, schedules: dict, bands, path, flat=None) -> Path:
    """Steps x rpm, colour = exact power over the step's optimum [%] (pitch trimmed to the
    thrust; white where the thrust is not reached, hatched grey past the schedule's limits:
    tip Mach, untrusted alpha); every schedule's rpm drawn on it, the no-go bands shaded and,
    with ``flat`` = {label: (K, 2) intervals}, the rpm intervals within 1 % / 3 % outlined."""
    from matplotlib.colors import ListedColormap

    fig, ax = _figure("Power map: exact power over each step's optimum (pitch trimmed)", "rpm")
    fig.set_size_inches(9.0, 5.2)
    steps = mission.step[pm.steps]
    x_edges = np.r_[steps - 0.5, steps[-1] + 0.5] if steps.size == mission.n_steps else None
    shown = np.where(pm.feasible, np.clip(penalty, 0.0, MAP_PENALTY_MAX), np.nan)
    mesh_x = x_edges if x_edges is not None else steps
    shading = "flat" if x_edges is not None else "nearest"
    dr = pm.rpm[1] - pm.rpm[0]
    y = np.r_[pm.rpm - 0.5 * dr, pm.rpm[-1] + 0.5 * dr] if shading == "flat" else pm.rpm
    mesh = ax.pcolormesh(mesh_x, y, shown.T, cmap="viridis_r", vmin=0.0,
                         vmax=MAP_PENALTY_MAX, shading=shading, rasterized=True)
    past_tip = pm.rpm[None, :] > pm.tip_rpm[:, None] + 1e-6
    outside = np.where(~pm.feasible & (np.isfinite(pm.power) | past_tip), 1.0, np.nan)
    ax.pcolormesh(mesh_x, y, outside.T, cmap=ListedColormap(["0.82"]), shading=shading,
                  rasterized=True)
    cb = fig.colorbar(mesh, ax=ax, pad=0.09)
    cb.set_label(f"power over step optimum [%] (clipped at {MAP_PENALTY_MAX:g})")
    ax.plot(steps, pm.tip_rpm, color="0.3", lw=0.8, ls="--", label="tip-Mach limit")
    for (label, (lo, hi)), ls in zip((flat or {}).items(), (":", "-."), strict=False):
        ax.plot(steps, lo, color="k", lw=0.7, ls=ls, label=f"within {label} of optimum")
        ax.plot(steps, hi, color="k", lw=0.7, ls=ls)
    others = iter(SCHEDULE_COLOURS[2:])
    for name, rpm in schedules.items():
        style = {"multi-rpm": MULTI_LINE, "multi-rpm (no bands)": MULTI_FREE,
                 "3-speed optimal": THREE_LINE}.get(name) or {"color": next(others, "k"),
                                                              "lw": 1.2}
        ax.plot(mission.step, rpm, label=name, **style)
    ax.set_ylim(pm.rpm[0], pm.rpm[-1])
    ax.set_xlim(mission.step[0] - 0.5, mission.step[-1] + 0.5)
    _shade_bands(ax, bands)
    ax.legend(fontsize=7, loc="lower left", ncol=2, framealpha=0.85)
    _phase_marks(ax, mission)
    return _save(fig, Path(path))
