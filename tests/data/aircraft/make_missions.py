"""Missions for the three q2 aircraft: point-mass model T = (D + W sin(gamma))/n per
propeller, ISA density; takeoff, climb, long cruise, descent, approach, go-around, circuit,
second approach. Run: PYTHONPATH=src python tests/data/aircraft/make_missions.py (writes
NAME.csv in the current folder; renamed NAME_mission.csv here)."""
import numpy as np

from propsched.atmosphere import isa

G = 9.80665
AC = {
    # name: mass kg, S m^2, n props, (cd0, k) clean, (cd0, k) flaps, cruise alt, cruise V,
    #       climb V, climb rate, approach V, takeoff V
    "uav25": (25.0, 1.2, 1, (0.030, 0.045), (0.050, 0.050), 800.0, 25.0, 20.0, 3.0, 17.0,
              16.0),
    "hialt": (4500.0, 25.8, 1, (0.024, 0.040), (0.045, 0.045), 9000.0, 145.0, 95.0, 6.0,
              48.0, 45.0),
    "q400ish": (28000.0, 63.0, 2, (0.026, 0.038), (0.050, 0.042), 6000.0, 170.0, 120.0, 7.0,
                62.0, 65.0),
}


def thrust(m, S, n, polar, h, V, vs):
    rho = isa(h).density_kgpm3
    q = 0.5 * rho * V * V
    W = m * G
    cl = W / (q * S)
    D = q * S * (polar[0] + polar[1] * cl * cl)
    return (D + W * vs / V) / n


def build(name):
    m, S, n, clean, flaps, hc, vc, vcl, rc, vap, vto = AC[name]
    rows = []

    def add(phase, h, V, vs, dt, pol):
        rows.append((phase, h, V, max(thrust(m, S, n, pol, h, V, vs), 0.02 * m * G / n), dt))

    add("takeoff", 0.0, vto, rc * 1.2, 20.0, flaps)
    ncl = 10
    t_climb = hc / rc
    for h, V in zip(np.linspace(150, hc, ncl), np.linspace(vto * 1.2, vcl, ncl), strict=True):
        add("climb", h, V, rc * (1 - 0.5 * h / hc), t_climb / ncl, clean)
    for _ in range(16):  # long cruise: 16 x 5 min
        add("cruise", hc, vc, 0.0, 300.0, clean)
    for h, V in zip(np.linspace(hc * 0.9, 500, 8), np.linspace(vc * 0.95, vap * 1.4, 8),
                    strict=True):
        add("descent", h, V, -rc * 0.8, (hc - 500) / (rc * 0.8) / 8, clean)
    for h in (400.0, 250.0, 120.0):
        add("approach", h, vap, -3.5, 40.0, flaps)
    for h, V in ((150.0, vap * 1.1), (300.0, vap * 1.25), (450.0, vap * 1.35)):
        add("go_around", h, V, rc * 1.1, 30.0, flaps)
    for _ in range(3):
        add("hold", 450.0, vap * 1.4, 0.0, 120.0, clean)
    for h in (350.0, 200.0, 60.0):
        add("approach", h, vap, -3.5, 40.0, flaps)
    with open(f"{name}.csv", "w") as f:
        f.write(f"# {name}: point-mass mission (make_missions.py), thrust per propeller\n")
        f.write("step,phase,altitude_m,velocity_mps,thrust_N,duration_s\n")
        for i, (ph, h, V, T, dt) in enumerate(rows, 1):
            f.write(f"{i},{ph},{h:.1f},{V:.2f},{T:.1f},{dt:.1f}\n")
    print(name, len(rows), "steps; thrust range", min(r[3] for r in rows), max(r[3] for r in rows))


for k in AC:
    build(k)
