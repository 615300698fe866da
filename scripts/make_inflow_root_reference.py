"""Write the inflow-root regression reference of tests/test_bem_inflow_roots.py: 48 hard single
points of the bundled propeller (static thrust into stall, near stall, windmilling/brake,
high tip Mach at sea level and 8 000 m), their inflow angles, thrust, power and status.

The stored file was written by main at a008b70 (before the issue #26 inflow-solve changes):

    PYTHONPATH=src python scripts/make_inflow_root_reference.py \\
        tests/data/bem/inflow_roots/hard_points_a008b70.npz
"""

import sys

import numpy as np

from propsched.analysis import clear_prepared, prepared_rotor
from propsched.bem import LossModel, Operating, analyze
from propsched.geometry import load_propeller


def hard_points(seed: int = 26) -> np.ndarray:
    """(48, 4) points: speed [m/s], rpm, beta75 [deg], altitude [m]; 12 of each kind."""
    rng = np.random.default_rng(seed)
    n = 12
    zero = np.zeros(n)
    static = (zero, rng.uniform(400, 2600, n), rng.uniform(10, 70, n), zero)
    stall = (rng.uniform(5, 40, n), rng.uniform(1500, 2600, n), rng.uniform(45, 75, n), zero)
    brake = (rng.uniform(80, 160, n), rng.uniform(500, 1800, n), rng.uniform(-10, 15, n), zero)
    mach = (rng.uniform(60, 140, n), rng.uniform(2600, 3300, n), rng.uniform(20, 50, n),
            rng.choice([0.0, 8000.0], n))
    return np.concatenate([np.stack(kind, axis=1) for kind in (static, stall, brake, mach)])


def main() -> None:
    pts = hard_points()
    clear_prepared()
    prop = load_propeller(None)
    rotor = prepared_rotor(prop).rotor
    results = [analyze(rotor, Operating.flight([v], [rpm], [h]),
                       np.radians([[beta]]) - prop.twist75_rad, LossModel())
               for v, rpm, beta, h in pts]
    np.savez(sys.argv[1], points=pts, phi=np.array([r.phi[0, 0] for r in results]),
             thrust=np.array([r.thrust.item() for r in results]),
             power=np.array([r.power.item() for r in results]),
             status=np.array([r.status.item() for r in results]))


if __name__ == "__main__":
    main()
