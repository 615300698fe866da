"""Shared plotting helpers (matplotlib, Agg backend: no display needed)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from propsched.io import atomic_path
from propsched.polars import ALPHA_GRID_DEG


def save_figure(fig, path) -> None:
    """Save ``fig`` to ``path`` atomically (PNG, 150 dpi) and close it."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=150, bbox_inches="tight", format="png")
    plt.close(fig)


def plot_airfoil_polars(db, name: str, path) -> None:
    """cl(alpha), cd(alpha) and cl/cd(alpha) of every Reynolds number of one airfoil (2 x 2
    panels with the section shape), the trusted range drawn solid and the post-stall model
    dashed, dotted lines at each polar's alpha of max cl/cd."""
    i = db.airfoil_index(name)
    name = str(db.airfoil_names[i])  # the database's spelling (the lookup ignores case)
    rows = np.flatnonzero(db.polar_airfoil == i)
    rows = rows[np.argsort(db.polar_re[rows])]
    fig, axes = plt.subplots(2, 2, figsize=(12, 8.5), constrained_layout=True)
    (ax_cl, ax_cd), (ax_ld, ax_shape) = axes
    for j in rows:
        p = db.polar(j)
        inside = ((np.radians(ALPHA_GRID_DEG) >= p.alpha_trusted_min)
                  & (np.radians(ALPHA_GRID_DEG) <= p.alpha_trusted_max))
        (line,) = ax_cl.plot(ALPHA_GRID_DEG, np.where(inside, p.cl, np.nan),
                             label=f"Re {p.re:.0e}")
        color = line.get_color()
        ax_cl.plot(ALPHA_GRID_DEG, p.cl, "--", color=color, lw=0.7)
        ax_cd.semilogy(ALPHA_GRID_DEG, np.where(inside, p.cd, np.nan), color=color)
        ax_cd.semilogy(ALPHA_GRID_DEG, p.cd, "--", color=color, lw=0.7)
        ax_ld.plot(ALPHA_GRID_DEG, p.cl / p.cd, color=color)
        ax_ld.axvline(np.degrees(p.alpha_max_ld), color=color, lw=0.8, ls=":")
    for ax, label, title in (
            (ax_cl, "lift coefficient cl", "solid: trusted range, dashed: post-stall model"),
            (ax_cd, "drag coefficient cd (log scale)", "solid: trusted, dashed: post-stall"),
            (ax_ld, "lift-to-drag ratio cl/cd", "dotted: alpha of max cl/cd (trusted range)")):
        ax.set_xlabel("angle of attack alpha [deg]")
        ax.set_ylabel(label)
        ax.set_title(title, fontsize=9)
        ax.grid(True, alpha=0.3)
    ax_ld.set_xlim(-20, 30)
    ax_cl.legend(fontsize=7, ncol=2)
    coords = db.coordinates(name)
    ax_shape.plot(coords[:, 0], coords[:, 1], "k-")
    ax_shape.set_aspect("equal")
    ax_shape.set_xlabel("x/c")
    ax_shape.set_ylabel("y/c")
    ax_shape.grid(True, alpha=0.3)
    ax_shape.set_title(f"section shape, t/c {db.airfoil_thickness[i]:.3f}, camber "
                       f"{db.airfoil_camber[i]:.3f}", fontsize=9)
    fig.suptitle(f"Polars of {name} ({db.airfoil_title[i].strip()}), "
                 f"{len(rows)} Reynolds numbers", fontsize=12)
    save_figure(fig, path)


def plot_performance(curves, path) -> None:
    """CT, CP and eta against the advance ratio J, one line per ``(label, rows)`` curve of
    :func:`propsched.analysis.performance_groups` (invalid BEM points left out); points with
    blade sections outside their trusted angle-of-attack range (status not ``ok``) are
    marked with a red cross."""
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    styles = ("-", "--", ":", "-.")
    marked = False
    for k, (label, rows) in enumerate(curves):  # CT(J) hardly depends on rpm: vary the dash
        ok = rows[rows.valid]
        stalled = ok[ok.status != "ok"]
        for ax, col in zip(axes, ("CT", "CP", "eta"), strict=True):
            ax.plot(ok.J, ok[col], marker=".", ls=styles[k % len(styles)], lw=1.1, ms=3,
                    label=label)
            if len(stalled):
                ax.plot(stalled.J, stalled[col], "x", color="red", ms=6, mew=1.3,
                        label=None if marked else "sections outside trusted alpha")
                marked = True
    for ax, col in zip(axes, ("thrust coefficient CT", "power coefficient CP",
                              "efficiency eta"), strict=True):
        ax.set_xlabel("advance ratio J = V / (n D)")
        ax.set_ylabel(col)
        ax.grid(True, alpha=0.3)
    axes[2].set_ylim(bottom=0.0)
    axes[0].legend(fontsize=8)
    save_figure(fig, path)
