"""Figures of the design study (paper Figs 5-12), written as PNG into the output folder.

* ``fig09_pareto.png``: final populations of every run, coloured by algorithm, the merged
  front, the selected design and (paper requirements) the paper's propeller (Fig. 9), in
  the first two objectives (not drawn for a single objective).
* ``fig10_twist.png`` / ``fig11_chord.png``: blade angle and chord along the radius of the
  selected design, with the bundled paper propeller for reference (paper requirements;
  Figs 10-11).
* ``fig12_blade.png``: 3-D view of one blade of the selected design (Fig. 12).
* ``fig05``-``fig08``: design exploration (Figs 5-8): the first two objectives over diameter
  x blade count and over diameter x hub ratio, from a sweep around the selected design
  (:func:`sweep`): airfoils and design-point rpm of the selected design, 17 diameters over
  the diameter bounds (paper: 1200-2000 mm in 50 mm steps), every blade count (hub ratio
  fixed), 11 hub ratios over their bounds (blades fixed). Files are named after the
  objective (``fig05_ptoc_diameter_blades.png`` for ``P_TOC_kW``). Designs violating a
  constraint are hatched; white where an objective does not exist (no MIL blade or a
  thrust unreachable). The sweep is written to ``exploration.csv``.

The figures are independent jobs (:data:`FIGURE_JOBS`, each sweep with its two maps): with
``design --workers N`` they are drawn on N local processes, byte for byte the same files.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.patches import Rectangle
from matplotlib.ticker import MaxNLocator

from propsched.config import current as current_config
from propsched.config import use
from propsched.design.outputs import StudyOutputs
from propsched.design.study import ALGORITHM_LABEL
from propsched.geometry import load_propeller
from propsched.io import atomic_path, write_csv_atomic
from propsched.parallel import engine, shared_value

COLORS = {"nsga2": "tab:blue", "agemoea": "tab:orange", "smsemoa": "tab:purple"}
MARKERS = {"nsga2": "o", "agemoea": "s", "smsemoa": "^"}


def _save(fig, path: Path) -> None:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=130, bbox_inches="tight", format="png")
    plt.close(fig)


def _unit(col: str) -> str:
    """``P_TOC_kW`` -> ``P_TOC [kW]``."""
    name, unit = col.rsplit("_", 1)
    return f"{name} [{unit}]"


def pareto_figure(path: Path, finals: pd.DataFrame, front: pd.DataFrame, selected: int,
                  paper: tuple[float, float] | None, labels: dict,
                  paper_note: str = "", objectives=("P_TOC_kW", "P_Toff_kW")) -> None:
    """Fig. 9: final populations (feasible members), merged front, selection, paper design,
    in the objectives ``objectives`` (x, y)."""
    xc, yc = objectives
    fig, ax = plt.subplots(figsize=(7.5, 5.5))
    for alg, grp in finals.groupby("algorithm", sort=False):
        f = grp[grp["feasible"]]
        ax.scatter(f[xc], f[yc], s=14, alpha=0.45, color=COLORS.get(alg),
                   marker=MARKERS.get(alg, "o"),
                   label=f"{labels.get(alg, alg)}: final populations ({len(f)} feasible)")
    if len(front):
        ax.step(front[xc], front[yc], where="post", color="k", lw=1.2,
                label=f"merged front ({len(front)} designs)")
        ax.scatter(front[xc], front[yc], s=10, color="k", zorder=3)
        sel = front.iloc[selected]
        ax.scatter([sel[xc]], [sel[yc]], s=220, facecolors="none",
                   edgecolors="tab:green", linewidths=2.5, zorder=4,
                   label=f"selected: {sel[xc]:.1f} / {sel[yc]:.1f}")
    if paper is not None and all(np.isfinite(paper)):
        ax.scatter([paper[0]], [paper[1]], marker="*", s=180, color="tab:red", zorder=4,
                   label=f"paper propeller (our MIL): {paper[0]:.1f} / {paper[1]:.1f} kW"
                   + paper_note)
    ax.set_xlabel(_unit(xc) + " per propeller")
    ax.set_ylabel(_unit(yc) + " per propeller")
    ax.set_title("Design study: final populations and merged Pareto front (cf. paper Fig. 9)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7.5, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=2,
              frameon=False)
    _save(fig, path)


def blade_figures(out: Path, prop, reference=None) -> None:
    """Figs 10-11: blade angle (zero pitch offset) and chord along r/R."""
    for name, key, ylabel in (("fig10_twist.png", "twist", "blade angle beta [deg]"),
                              ("fig11_chord.png", "chord", "chord c/R [-]")):
        fig, ax = plt.subplots(figsize=(6.5, 4.2))
        for p, style, label in ((prop, "-o", "selected design"),
                                (reference, "--", "paper propeller (bundled, our MIL)")):
            if p is None:
                continue
            y = np.degrees(p.twist_rad) if key == "twist" else p.chord_m / p.radius_m
            ax.plot(p.r_over_R, y, style, ms=3, label=f"{label}: D={p.diameter_m * 1000:.0f} "
                    f"mm, B={p.blades}")
        for s in prop.stations:
            ax.axvline(s.r_over_R, color="0.7", lw=0.8, ls=":")
        ax.set_xlabel("r/R [-]")
        ax.set_ylabel(ylabel)
        ax.set_title(("Blade angle at zero pitch offset" if key == "twist" else "Chord")
                     + " along the radius (cf. paper Fig. " + ("10)" if key == "twist"
                                                                else "11)"))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        _save(fig, out / name)


def blade_3d_figure(path: Path, prop) -> None:
    """Fig. 12: one blade as stacked sections (quarter chords on the pitch axis, each at its
    blade angle; x the direction of rotation, y downstream, z radial), true scale, next to
    the same sections seen along the radius (the twist)."""
    coords = prop.section_coordinates()  # (S, npts, 2), unit chord
    R = prop.radius_m
    c = prop.chord_m[:, None]
    beta = prop.twist_rad[:, None]
    xc = (coords[:, :, 0] - 0.25) * c
    yc = coords[:, :, 1] * c
    # x: direction of rotation, y: downstream. The leading edge meets the relative wind
    # (ahead in x, upstream in y), the chord line makes the blade angle beta with the plane
    # of rotation, and the suction (upper) side faces upstream.
    X = -xc * np.cos(beta) - yc * np.sin(beta)
    Y = xc * np.sin(beta) - yc * np.cos(beta)
    Z = np.broadcast_to((prop.r_over_R * R)[:, None], X.shape)
    fig = plt.figure(figsize=(11, 6.5))
    grid = fig.add_gridspec(1, 2, width_ratios=[1.25, 1.0], wspace=0.15)
    ax = fig.add_subplot(grid[0, 0], projection="3d")
    ax.plot_surface(X, Y, Z, color="tab:blue", alpha=0.8, linewidth=0, antialiased=True,
                    shade=True)
    for k in range(0, len(X), 5):
        ax.plot(X[k], Y[k], Z[k], color="k", lw=0.6)
    # true scale: the box has the blade's own extents
    ax.set_box_aspect((np.ptp(X), np.ptp(Y), np.ptp(Z)), zoom=1.2)
    ax.xaxis.set_major_locator(MaxNLocator(2))
    ax.yaxis.set_major_locator(MaxNLocator(2))
    ax.zaxis.set_major_locator(MaxNLocator(5))
    ax.set_xlabel("x [m]", fontsize=8)
    ax.set_ylabel("y [m]", fontsize=8)
    ax.set_zlabel("r [m]", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.view_init(elev=15, azim=-125)  # from upstream, facing the suction side
    ax2 = fig.add_subplot(grid[0, 1])
    cmap = plt.get_cmap("viridis")
    r = prop.r_over_R * R
    norm = plt.Normalize(float(r[0]), float(r[-1]))
    for k in range(0, len(X), 3):
        ax2.plot(X[k], Y[k], color=cmap(norm(r[k])), lw=1.0)
    fig.colorbar(plt.cm.ScalarMappable(norm=norm, cmap=cmap), ax=ax2, shrink=0.8,
                 label="section radius r [m] (hub to tip)")
    ax2.set_aspect("equal")
    ax2.set_xlabel("x (direction of rotation) [m]")
    ax2.set_ylabel("y (downstream) [m]")
    ax2.set_title("sections seen along the radius (every 3rd)", fontsize=9)
    ax2.grid(alpha=0.3)
    # the 3-D panel's caption is in the figure title: an axes title would sit on its z ticks
    fig.suptitle(f"Selected blade (cf. paper Fig. 12): D={prop.diameter_m * 1000:.0f} mm, "
                 f"B={prop.blades}, hub {prop.hub_ratio:.3f}\nleft: one blade, true scale; "
                 "right: its sections seen along the radius", fontsize=11)
    _save(fig, path)


#: the exploration sweeps, in exploration.csv and figure-number order
SWEEP_KINDS = ("blades", "hub")


def sweep(problem, X0: np.ndarray, kinds=SWEEP_KINDS) -> pd.DataFrame:
    """Design exploration around X0 (8 variables): diameter x blades (hub fixed) and diameter
    x hub ratio (blades fixed) over the requirements' bounds, one batch evaluation each
    (``kinds``: which of the two)."""
    lo, hi, step = problem.xl, problem.xu, problem.var_step

    def grid(j, n):
        v = np.unique(np.linspace(lo[j], hi[j], n).round().astype(np.int64))
        return lo[j] + (v - lo[j]) // step[j] * step[j]

    d = np.unique(grid(4, 17))
    rows = []
    for kind in kinds:
        second = np.arange(lo[5], hi[5] + 1) if kind == "blades" else np.unique(grid(6, 11))
        D, S = np.meshgrid(d, second, indexing="ij")
        X = np.repeat(X0[None, :], D.size, axis=0)
        X[:, 4] = D.ravel()
        X[:, 5 if kind == "blades" else 6] = S.ravel()
        ev = problem.evaluate_batch(X)
        cols = {"sweep": kind, "diameter_mm": X[:, 4], "blades": X[:, 5],
                "hub_ratio": X[:, 6] / 1000.0}
        scale = [3.6e6 if c.endswith("_kWh") else 1.0 if c.endswith("_kg") else 1e3
                 for c in problem.objective_names]
        for j, c in enumerate(problem.objective_names):
            cols[c] = ev.objectives[:, j] / scale[j]
        cols["feasible"] = ev.feasible
        cols["n_violated"] = (ev.G > 0).sum(axis=1)
        cols["violated"] = [";".join(c for c, g in zip(problem.constraints, row, strict=True)
                                     if g > 0) for row in ev.G]
        rows.append(pd.DataFrame(cols))
    return pd.concat(rows, ignore_index=True)


def _figure_name(number: int, col: str, kind: str) -> str:
    """``fig05_ptoc_diameter_blades.png`` for objective ``P_TOC_kW``."""
    tag = "".join(col.rsplit("_", 1)[0].split("_")).lower()
    return f"fig{number:02d}_{tag}_diameter_{kind}.png"


def exploration_figures(out: Path, table: pd.DataFrame, selected: dict, objectives,
                        kinds=SWEEP_KINDS) -> None:
    """Figs 5-8 from :func:`sweep`, for the first two objectives (``kinds``: the figures of
    these sweeps)."""
    objectives = list(objectives)[:2]
    specs = [(_figure_name(5 + 2 * i + j, col, kind), kind, col, str(5 + 2 * i + j))
             for i, kind in enumerate(SWEEP_KINDS) if kind in kinds
             for j, col in enumerate(objectives)]
    for name, kind, col, fig_no in specs:
        t = table[table["sweep"] == kind]
        ycol = "blades" if kind == "blades" else "hub_ratio"
        xs = np.sort(t["diameter_mm"].unique())
        ys = np.sort(t[ycol].unique())
        Zv = t.pivot(index=ycol, columns="diameter_mm", values=col).reindex(index=ys,
                                                                            columns=xs)
        Z = Zv.to_numpy(dtype=float)
        fig, ax = plt.subplots(figsize=(7, 4.8))
        dx = np.diff(xs).min() if len(xs) > 1 else 1.0
        dy = np.diff(ys).min() if len(ys) > 1 else 1.0
        extent = (xs[0] - dx / 2, xs[-1] + dx / 2, ys[0] - dy / 2, ys[-1] + dy / 2)
        ax.set_facecolor("white")
        im = ax.imshow(np.ma.masked_invalid(Z), origin="lower", aspect="auto", extent=extent,
                       cmap="viridis_r", interpolation="nearest")
        cbar = fig.colorbar(im, ax=ax, label=_unit(col))
        if np.isfinite(Z).sum() >= 4:
            try:  # contour levels marked on the colour bar: no labels piling up in the map
                cs = ax.contour(xs, ys, np.ma.masked_invalid(Z), colors="w", linewidths=0.7,
                                levels=8)
                cbar.add_lines(cs)
            except (ValueError, TypeError):  # too few finite points for contours
                pass
        handles = _hatch_failures(ax, t, xs, ys, ycol, dx, dy)
        handles.append(ax.plot([selected["diameter_mm"]], [selected[ycol]], "r*", ms=14,
                               ls="none", label="selected design")[0])
        if (~np.isfinite(Z)).any():
            handles.append(Rectangle((0, 0), 1, 1, facecolor="white", edgecolor="0.5",
                                     label="white: no value (" + WHITE_CELLS.get(
                                         col, "not evaluated") + ")"))
        ax.set_xlabel("diameter [mm]")
        ax.set_ylabel("blades" if kind == "blades" else "hub/diameter ratio")
        ax.set_title(f"{OBJECTIVE_TITLES.get(col, _unit(col))} around the selected design "
                     f"(cf. paper Fig. {fig_no})\n"
                     "hatched: infeasible, by the first constraint that fails", fontsize=9)
        ax.legend(handles=handles, fontsize=7, loc="upper left", bbox_to_anchor=(0.0, -0.13),
                  ncol=2, frameon=False)
        _save(fig, out / name)


#: title of an objective's exploration map, and why one of its cells has no value
OBJECTIVE_TITLES = {"P_TOC_kW": "top-of-climb power", "P_Toff_kW": "takeoff power"}
WHITE_CELLS = {"P_TOC_kW": "no MIL blade", "P_Toff_kW": "no feasible takeoff trim"}

#: hatch of the cells whose first failing constraint is the k-th most frequent one
HATCHES = ("///", "\\\\\\", "xxx", "...", "---", "|||", "ooo")


def _hatch_failures(ax, t: pd.DataFrame, xs, ys, ycol, dx, dy) -> list:
    """Hatch every infeasible cell of the map with the pattern of its first failing
    constraint (:meth:`propsched.design.problem.DesignProblem.constraint_names` order);
    legend handles naming each constraint and its cell count."""
    bad = t[~t["feasible"].astype(bool)]
    first = bad["violated"].fillna("").astype(str).str.split(";").str[0]
    order = first.value_counts()
    handles = []
    for k, (name, count) in enumerate(order.items()):
        hatch = HATCHES[k % len(HATCHES)]
        cells = bad[first == name]
        for x, y in zip(cells["diameter_mm"], cells[ycol], strict=True):
            ax.add_patch(Rectangle((x - dx / 2, y - dy / 2), dx, dy, fill=False, hatch=hatch,
                                   lw=0, edgecolor="0.15"))
        handles.append(Rectangle((0, 0), 1, 1, fill=False, hatch=hatch, edgecolor="0.15",
                                 label=f"fails {name or 'a constraint'} ({count} cells)"))
    return handles


#: the figure jobs of :func:`all_figures`, costliest first (a sweep's evaluation and maps)
FIGURE_JOBS = ("explore:blades", "explore:hub", "fig12", "fig10-11", "fig09")
_STUDY = "design_study_outputs"  # the engine's shared value: (out, StudyOutputs, RunConfig)


def all_figures(out: Path, outputs: StudyOutputs, workers: int = 1) -> None:
    """Every figure of a study written by :func:`propsched.design.outputs.write_outputs`,
    and the exploration sweep (``exploration.csv``). The figures are independent: with
    ``workers > 1`` they are drawn by that many local processes (the study outputs placed on
    each once, :func:`propsched.parallel.engine`); the files are the same either way."""
    shared = {_STUDY: (Path(out), outputs, current_config())}
    with engine(None, max(1, min(workers, len(FIGURE_JOBS))), shared=shared) as eng:
        parts = eng.map(_draw, FIGURE_JOBS)
    write_csv_atomic(out / "exploration.csv",
                     pd.concat([p for p in parts if p is not None], ignore_index=True))


def _draw(job: str) -> pd.DataFrame | None:
    """One job of :data:`FIGURE_JOBS` (in this process or a worker); an exploration job
    returns its sweep's rows (under the study's run configuration)."""
    out, outputs, config = shared_value(_STUDY)
    with use(config):
        return _draw_job(job, out, outputs)


def _draw_job(job: str, out, outputs) -> pd.DataFrame | None:
    problem = outputs.problem
    objectives = problem.objective_names
    paper_ev = outputs.paper_evaluation
    prop = outputs.propeller
    if job.startswith("explore:"):
        kind = job.split(":", 1)[1]
        sel = outputs.front.iloc[outputs.selected_row]
        rows = np.array([[sel[f"x{k}_polar"] for k in range(1, 5)]], dtype=np.int64)
        X0 = np.array([*problem.variables_from_rows(rows)[0], sel["diameter_mm"],
                       sel["blades"], round(float(sel["hub_ratio"]) * 1000),
                       sel[f"rpm_{problem.dp.name}"]], dtype=np.int64)
        table = sweep(problem, X0, (kind,))
        exploration_figures(out, table, {"diameter_mm": X0[4], "blades": X0[5],
                                         "hub_ratio": X0[6] / 1000.0}, objectives, (kind,))
        return table
    if job == "fig12":
        blade_3d_figure(out / "fig12_blade.png", prop)
    elif job == "fig10-11":
        blade_figures(out, prop, load_propeller(None) if paper_ev is not None else None)
    elif job == "fig09" and len(objectives) >= 2:
        paper, note = None, ""
        if paper_ev is not None:
            paper = tuple(float(v) for v in paper_ev.objectives[0] / 1e3)
            violated = [c for c, g in zip(problem.constraints, paper_ev.G[0], strict=True)
                        if g > 0]
            note = f" (infeasible here: {', '.join(violated)})" if violated else ""
        pareto_figure(out / "fig09_pareto.png", outputs.finals, outputs.front,
                      outputs.selected_row, paper, ALGORITHM_LABEL, note, objectives[:2])
    return None
