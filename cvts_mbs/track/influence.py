"""Static influence line of the rail on periodic point supports: the deflection at a unit vertical load as
the load moves along a bay (pad, quarter span, mid-span, ...), exact.

The rail is the infinite Timoshenko rail on identical supports every d (`PeriodicRail` at 0 Hz: the bay
transfer matrices are exact at omega = 0, and every static Floquet wave decays). The receptance at the
load point, w(x_F) / F, varies with x_F over a bay: this is the parametric stiffness variation that a
wheel rolling over discrete supports sees (at the pad-passing frequency V / d and its harmonics).
"""

import numpy as np

from .. import checks
from ..errors import InputError
from .dynamic_stiffness import PeriodicRail


def static_influence_line(beam, spacing_m, support_stiffness_N_m, load_positions_m):
    """Static deflection at a unit load, as a function of the load position in its bay, m/N.

    Parameters
    ----------
    beam : `TimoshenkoBeam` (its loss factor does not matter at 0 Hz)
    spacing_m : d, support spacing, m
    support_stiffness_N_m : static stiffness of one support, N/m (> 0, real)
    load_positions_m : (n_x,) load positions measured from a support, m (any real values; 0 = on a
        support, d / 2 = mid-span)

    Returns
    -------
    (n_x,) w(x_F) / F at the load point, m/N, periodic in x_F with period d and even about the supports
    """
    stiffness = float(checks.positive("support_stiffness_N_m", support_stiffness_N_m))
    positions = np.atleast_1d(checks.as_finite_array("load_positions_m", load_positions_m))
    if positions.ndim != 1:
        raise InputError(f"load_positions_m: must be a scalar or 1-D, got shape {positions.shape}")
    rail = PeriodicRail(beam, [0.0], spacing_m, stiffness)
    return np.array([rail.receptance(x, [x])[0, 0].real for x in positions])
