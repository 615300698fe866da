"""The schedules' operating points on the powertrain map (matplotlib, Agg backend).

Electric: drive efficiency (battery to propeller shaft) over motor rpm and torque; turboshaft:
specific fuel consumption over engine rpm and shaft power, at the mission's duration-weighted
mean altitude and speed (the map depends on them; the points are each at their own step's).
The limits are drawn as lines; every schedule's steps as markers."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from propsched.io import atomic_path

MARKERS = ("o", "s", "^", "D", "v", "P", "X")


def operating_points_figure(powertrain, altitude_m, velocity_mps, duration_s, points: dict,
                            path) -> Path:
    """Draw ``points`` (name -> (propeller rpm, propeller shaft power [W]) per step) on the
    map of ``powertrain`` and save the PNG to ``path``."""
    pt, g, lim = powertrain, powertrain.gearbox, powertrain.limits
    ops = {name: pt.operating_point(rpm, power, altitude_m, velocity_mps)
           for name, (rpm, power) in points.items()}
    rpm_all = np.concatenate([o["rpm"] for o in ops.values()])
    p_all = np.concatenate([o["power_W"] for o in ops.values()])
    r_hi = lim.max_rpm if lim.max_rpm is not None else 1.1 * rpm_all.max()
    r_lo = min(0.5 * r_hi, 0.9 * rpm_all.min())
    p_hi = lim.max_power_W if lim.max_power_W is not None else 1.2 * p_all.max()
    w = np.asarray(duration_s, float)
    h = float(np.average(altitude_m, weights=w))
    v = float(np.average(velocity_mps, weights=w))
    rpm = np.linspace(r_lo, r_hi, 120)
    electric = pt.kind == "electric"
    fig, ax = plt.subplots(figsize=(8.5, 6))
    if electric:
        q_hi = lim.max_torque_Nm if lim.max_torque_Nm is not None else p_hi / (r_lo * np.pi / 30)
        y = np.linspace(0.03 * q_hi, 1.05 * q_hi, 100)
        R, Y = np.meshgrid(rpm, y)
        power = Y * R * np.pi / 30.0
        ylab, pts = "motor torque [N m]", {n: o["torque_Nm"] for n, o in ops.items()}
    else:
        y = np.linspace(0.05 * p_hi, 1.05 * p_hi, 100)
        R, Y = np.meshgrid(rpm, y)
        power = Y
        ylab, pts = "engine shaft power [kW]", {n: o["power_W"] / 1e3 for n, o in ops.items()}
    rate = pt.consumption_of_steps(R.ravel() / g.ratio, power.ravel() * g.efficiency,
                                   np.full(R.size, h), np.full(R.size, v)).reshape(R.shape)
    if electric:
        field = power * g.efficiency / rate
        label = "drive efficiency, battery to propeller shaft [-]"
        levels = np.linspace(np.nanpercentile(field, 5), np.nanmax(field), 15)
    else:
        field = rate / power * 3.6e6
        label = f"SFC [kg/kWh] at {h:.0f} m, {v:.0f} m/s (mission mean)"
        levels = np.linspace(np.nanmin(field), min(np.nanmax(field), 2 * np.nanmin(field)), 15)
        Y = Y / 1e3
    cs = ax.contourf(R, Y, field, levels=levels, cmap="viridis", extend="both")
    fig.colorbar(cs, ax=ax, label=label)
    if electric and lim.max_power_W is not None:
        ax.plot(rpm, lim.max_power_W / (rpm * np.pi / 30.0), "r--", lw=1.2, label="power limit")
    if electric and lim.max_torque_Nm is not None:
        ax.axhline(lim.max_torque_Nm, color="r", lw=1.2, label="torque limit")
    if not electric and lim.max_power_W is not None:
        ax.axhline(lim.max_power_W / 1e3, color="r", lw=1.2, label="power limit")
    if not electric and lim.max_torque_Nm is not None:
        ax.plot(rpm, lim.max_torque_Nm * rpm * np.pi / 30.0 / 1e3, "r--", lw=1.2,
                label="torque limit")
    if lim.max_rpm is not None:
        ax.axvline(lim.max_rpm, color="r", lw=1.2, ls=":", label="speed limit")
    for k, (name, o) in enumerate(ops.items()):
        ax.scatter(o["rpm"], pts[name], s=18, marker=MARKERS[k % len(MARKERS)],
                   facecolors="none" if k else "white", edgecolors="w" if k == 0 else f"C{k}",
                   linewidths=1.0, label=name, zorder=3)
    ax.set_xlim(r_lo, 1.02 * r_hi)
    ax.set_ylim(y[0] / (1e3 if not electric else 1.0), y[-1] / (1e3 if not electric else 1.0))
    ax.set_xlabel("engine / motor speed [rpm]")
    ax.set_ylabel(ylab)
    ax.set_title(f"{pt.name}: the schedules' operating points", fontsize=10)
    ax.legend(fontsize=8, loc="upper left", framealpha=0.8)
    fig.tight_layout()
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return path
