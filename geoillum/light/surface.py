"""Surface lighting: Lambert illuminance (Eq. 20) and reflected luminance (Eq. 21)."""
from __future__ import annotations

import numpy as np


def cos_incidence(normal_enu, direction_enu):
    """cos θ_s: dot product of the cell's unit normal and the unit vector to the source [-].

    Both are (east, north, up) triples of arrays that broadcast against each other.
    """
    return normal_enu[0] * direction_enu[0] + normal_enu[1] * direction_enu[1] + normal_enu[2] * direction_enu[2]


def lambert_lux(direct_normal_lux, cos_theta):
    """Illuminance on the surface, E_DV = E_DN·max(cos θ_s, 0) (Eq. 20) [lux]."""
    return direct_normal_lux * np.maximum(cos_theta, 0.0)


def diffuse_on_tilt_lux(horizontal_lux, *, normal_up=None, sky_view=None):
    """Illuminance from an isotropic diffuse sky on a tilted cell [lux] (beyond paper).

    With a sky-view factor V (from terrain horizons), E = E_h·V; without one, the isotropic
    sky seen by a plane of slope s is E_h·(1 + cos s)/2.
    """
    if sky_view is not None:
        return horizontal_lux * sky_view
    if normal_up is None:
        return horizontal_lux
    return horizontal_lux * 0.5 * (1.0 + normal_up)


def luminance_cd_m2(illuminance_lux, *, k_norm=1.0):
    """Reflected luminance of a Lambertian surface, R = E_DV·K_norm/π (Eq. 21) [cd/m²]."""
    return illuminance_lux * (np.asarray(k_norm) / np.pi)
