"""Blade material presets with their sources, and the quasi-isotropic laminate of classical
lamination theory.

Each preset is a :class:`~propsched.structure.stations.Material` (homogeneous over the
section): E, G, density and a design allowable stress (the strength the root-stress check
divides by its safety factor, :mod:`propsched.structure.sizing`):

==================  ========  ========  ==========  ==========  ==============================
preset              E [GPa]   G [GPa]   rho [kg/m3] allow [MPa] source
==================  ========  ========  ==========  ==========  ==============================
steel               200       76.9      7850        860         paper 6.2; AISI 4340 proof
aluminium_7075_t6   71.7      26.9      2810        503         MMPDS-01, 7075-T6 sheet Fty
carbon_epoxy_qi     69.7      26.9      1600        279         T300/5208 [0/+-45/90]s, CLT
wood_birch          13.9      1.03      690         56.3        Wood Handbook, yellow birch
==================  ========  ========  ==========  ==========  ==============================

The carbon/epoxy laminate: Tsai & Hahn, "Introduction to Composite Materials" (1980), Table
1.4, T300/5208 ply (E1 181 GPa, E2 10.3 GPa, G12 7.17 GPa, nu12 0.28, 1600 kg/m^3); the
in-plane moduli of any quasi-isotropic stacking follow from the ply invariants U1, U4, U5
(Tsai & Pagano 1968): E = (U1^2 - U4^2)/U1, G = U5 = (U1 - U4)/2, nu = U4/U1
(:func:`quasi_isotropic`). Its allowable is a design strain of 0.4 % times E, the usual
damage-tolerant, hot-wet ultimate strain of carbon/epoxy primary structure (Niu, "Composite
Airframe Structures", 1992, section 5.3) -- well below the laminate's pristine strength.
Wood: USDA Forest Products Laboratory, "Wood Handbook" (FPL-GTR-190, 2010), Tables 5-3a and
5-1 (yellow birch at 12 % moisture: E_L 13.9 GPa, G_LR / E_L 0.074, specific gravity 0.62,
so about 690 kg/m^3 moist, compression parallel to the grain 56.3 MPa -- lower than its
tension and bending strength, so the allowable). Wood is strongly orthotropic: only the
along-grain E and the LR shear modulus enter this beam model.
"""

from __future__ import annotations

from propsched.errors import UserError
from propsched.structure.stations import STEEL, Material


def quasi_isotropic(e1: float, e2: float, g12: float, nu12: float) -> tuple[float, float,
                                                                                float]:
    """(E, G, nu) of a quasi-isotropic laminate of a ply (E1, E2, G12, nu12) from the ply
    invariants (classical lamination theory; Tsai & Pagano 1968)."""
    nu21 = nu12 * e2 / e1
    d = 1.0 - nu12 * nu21
    q11, q22, q12, q66 = e1 / d, e2 / d, nu12 * e2 / d, g12
    u1 = (3 * q11 + 3 * q22 + 2 * q12 + 4 * q66) / 8.0
    u4 = (q11 + q22 + 6 * q12 - 4 * q66) / 8.0
    return (u1 * u1 - u4 * u4) / u1, 0.5 * (u1 - u4), u4 / u1


_QI_E, _QI_G, _QI_NU = quasi_isotropic(181e9, 10.3e9, 7.17e9, 0.28)

PRESETS: dict[str, Material] = {
    "steel": STEEL,
    "aluminium_7075_t6": Material(
        "aluminium 7075-T6", 71.7e9, 2810.0, 0.33, shear_Pa=26.9e9, allowable_Pa=503e6,
        source="MMPDS-01 Table 3.7.6.0(b1), 7075-T6 sheet: E 71.7 GPa, G 26.9 GPa, "
               "0.101 lb/in^3, Fty 73 ksi (503 MPa)"),
    "carbon_epoxy_qi": Material(
        "carbon/epoxy quasi-isotropic laminate (T300/5208 [0/+-45/90]s)", _QI_E, 1600.0,
        _QI_NU, shear_Pa=_QI_G, allowable_Pa=0.004 * _QI_E,
        source="ply: Tsai & Hahn 1980 Table 1.4 (T300/5208); laminate: ply invariants "
               "(Tsai & Pagano 1968); allowable: 0.4 % design strain x E (Niu 1992)"),
    "wood_birch": Material(
        "yellow birch (along the grain)", 13.9e9, 690.0, 0.3, shear_Pa=0.074 * 13.9e9,
        allowable_Pa=56.3e6,
        source="USDA FPL Wood Handbook (FPL-GTR-190, 2010) Tables 5-1, 5-3a: yellow birch "
               "at 12 % moisture"),
}


def material_preset(name: str, where: str = "material") -> Material:
    """The preset called ``name`` (one UserError line listing the presets otherwise)."""
    try:
        return PRESETS[name]
    except KeyError:
        raise UserError(f"{where}: unknown material {name!r}; presets: "
                        f"{', '.join(PRESETS)} (or give E_GPa, G_GPa, density_kgpm3 and "
                        "allowable_MPa)") from None


def material_from_json(data, where: str) -> Material:
    """A Material from the ``material`` object of a propeller JSON's ``structure`` block."""
    if not isinstance(data, dict):
        raise UserError(f"{where}: structure.material must be an object with E_Pa, G_Pa, "
                        "rho_kgpm3")
    try:
        return Material(str(data.get("name", "material")), float(data["E_Pa"]),
                        float(data["rho_kgpm3"]), float(data.get("poisson", 0.3)),
                        shear_Pa=None if data.get("G_Pa") is None else float(data["G_Pa"]),
                        allowable_Pa=None if data.get("allowable_Pa") is None
                        else float(data["allowable_Pa"]), source=str(data.get("source", "")))
    except (KeyError, TypeError, ValueError) as exc:
        raise UserError(f"{where}: structure.material needs numbers E_Pa, rho_kgpm3 (and "
                        f"optionally G_Pa, poisson, allowable_Pa): {exc}") from None
