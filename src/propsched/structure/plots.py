"""Campbell diagram with engine-order lines and shaded no-go bands (paper Figs. 21 and 22)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from propsched.io import atomic_path
from propsched.structure.nogo import outward

#: colours per mode family (blues flapwise, reds edgewise, greens torsion), distinct within a
#: family up to its length; further modes get a colour of their own from tab20
_COLORS = {"flap": ["tab:blue", "tab:cyan", "navy", "steelblue", "deepskyblue"],
           "edge": ["tab:red", "tab:orange", "maroon", "salmon", "chocolate"],
           "tors": ["tab:green", "olive", "darkgreen", "limegreen"]}


def _mode_color(name: str, j: int):
    fam = name[:4]
    digits = name.rstrip("0123456789")
    num = int(name[len(digits):]) - 1 if name[len(digits):].isdigit() else 0
    if fam in _COLORS and num < len(_COLORS[fam]):
        return _COLORS[fam][num]
    return plt.get_cmap("tab20")(j % 20)


def plot_campbell(result, orders, bands=(), path="campbell.png", rpm_range=None,
                  crossings=None, title=None, operating_range=None) -> Path:
    """Save a Campbell diagram PNG: tracked natural frequencies [Hz] vs rpm, engine-order lines
    EO rpm/60, no-go bands shaded and crossings marked.

    ``rpm_range`` = (lo, hi) zooms on that rpm range (paper Fig. 22: 350-750 rpm) with the
    frequency axis fitted to the curves in it; ``operating_range`` is drawn as dotted limits.
    """
    rpm = np.asarray(result.rpm, dtype=float)
    lo, hi = (float(rpm[0]), float(rpm[-1])) if rpm_range is None else map(float, rpm_range)
    fine = np.linspace(rpm[0], rpm[-1], max(400, 8 * rpm.size))
    sel = (rpm >= lo) & (rpm <= hi)
    in_range = result.freq_hz[sel] if np.any(sel) else result.freq_hz
    fmin = 0.0
    if rpm_range is None:
        fmax = 1.08 * float(np.nanmax(in_range))
    else:  # zoom on where the engine-order lines are, keeping at least the lowest mode
        fmax = 1.15 * max(max(orders) * hi / 60.0, float(np.nanmin(in_range)))

    fig, ax = plt.subplots(figsize=(10.5, 6), dpi=120)
    shown = [b for b in bands if not (b.rpm_max < lo or b.rpm_min > hi)]
    levels: list[list[float]] = []  # label x-extents per height level, to avoid overlaps
    width = 0.035 * (hi - lo)
    for band in shown:
        ax.axvspan(band.rpm_min, band.rpm_max, color="tab:red", alpha=0.18, lw=0)
        xc = float(np.clip(0.5 * (band.rpm_min + band.rpm_max), lo + 0.02 * (hi - lo),
                           hi - 0.02 * (hi - lo)))
        level = next((k for k, xs in enumerate(levels) if all(abs(xc - x) > width for x in xs)),
                     len(levels))
        if level == len(levels):
            levels.append([])
        levels[level].append(xc)
        ax.text(xc, fmax - (0.02 + 0.30 * (level % 3)) * (fmax - fmin),
                f"{band.mode} x EO{band.engine_order}\n"
                f"{'-'.join(f'{e:.0f}' for e in outward(band.rpm_min, band.rpm_max))}",
                rotation=90, ha="center", va="top", fontsize=7, color="darkred",
                bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.7})
    for eo in orders:
        ax.plot(fine, eo * fine / 60.0, color="0.45", lw=0.9, ls="--", zorder=1)
        # label just inside the point where the line leaves the frame (right or top edge)
        r_end = min(hi, 60.0 * fmax / eo)
        if r_end > lo + 0.05 * (hi - lo) and eo * r_end / 60.0 > fmin:
            r_lab = r_end - 0.01 * (hi - lo)
            ax.text(r_lab, eo * r_lab / 60.0, f"EO {eo} ", fontsize=8, color="0.3",
                    ha="right", va="bottom")
    for j, name in enumerate(result.mode_names):
        color = _mode_color(name, j)
        curve = result.curve(name)
        ax.plot(fine, curve(fine), color=color, lw=1.6, label=name, zorder=3)
        ax.plot(rpm, result.freq_hz[:, j], "o", color=color, ms=2.5, zorder=3)
    if crossings:
        cr = [c for c in crossings if lo <= c.rpm <= hi]
        if cr:
            ax.plot([c.rpm for c in cr], [c.freq_hz for c in cr], "o", mfc="none",
                    mec="k", ms=6, zorder=4, label="crossings")
    if operating_range is not None:
        for k, x in enumerate(operating_range):
            ax.axvline(x, color="k", ls=":", lw=1.2,
                       label=f"operating range {operating_range[0]:g}-{operating_range[1]:g} "
                             "rpm" if k == 0 else None)
    ax.set_xlim(lo, hi)
    ax.set_ylim(fmin, fmax)
    ax.set_xlabel("rotational speed [rpm]")
    ax.set_ylabel("frequency [Hz]")
    ax.set_title(title or "Campbell diagram")
    ax.grid(True, alpha=0.3)
    # outside the axes: inside it would cover band labels
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, framealpha=0.9)
    fig.tight_layout()
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)
    return path
