"""Compiled (numba) kernels of the co-simulation's hot path.

The element laws are those of `cvts_mbs.elements` (Hertz with series compliance, `HertzContact`; Berg
friction, `BergStepper`), written here as loops for the per-step contact and pad-friction solve; the
tests hold them to their numpy forms (1e-12). Compiled once per machine and cached (``cache=True``:
next to this file, or in numba's user cache directory where the package folder is not writable).

Units: approaches and deflections m, forces N, stiffnesses N/m, compliances m/N.
"""

import numpy as np
from numba import njit

#: Newton iterations at most of the Hertz approach with series compliance (`HertzContact.ITERATIONS`).
HERTZ_ITERATIONS = 12
#: Iterations at most of the contact and pad-friction solve (`solve_contacts`).
SOLVE_ITERATIONS = 60


@njit(cache=True)
def hertz_force(approach, G, compliance):
    """Hertz force p (N) and tangent dp/d(approach) (N/m) of each contact (paper Eq. 11 with the rail's
    residual flexibility in series: d = G p^(2/3) + c p, `HertzContact`); 0 where the approach is <= 0.

    approach, G (m/N^(2/3)), compliance (m/N): (n,) arrays."""
    n = approach.size
    force = np.zeros(n)
    tangent = np.zeros(n)
    for i in range(n):
        d = approach[i]
        if d <= 0.0:
            continue
        g, c = G[i], compliance[i]
        u = d
        if c > 0.0:
            u = max(d - c * (d / g) ** 1.5, 0.5 * d)
            for iteration in range(HERTZ_ITERATIONS):
                root = np.sqrt(u / g)
                residual = u + c * root**3 - d
                u = max(u - residual / (1.0 + 1.5 * c * root / g), 0.0)
                if iteration >= 2 and abs(residual) <= 1e-13 * d:
                    break
        force[i] = (u / g) ** 1.5
        k_hertz = 1.5 * np.sqrt(u) / g**1.5
        tangent[i] = k_hertz / (1.0 + c * k_hertz)
    return force, tangent


@njit(cache=True)
def berg_trial(x, x0, x_last, f_last, direction, x_ref, f_ref, x2, f_max):
    """Berg friction force (N) and tangent (N/m) at the trial displacements x (m), from the committed
    state (`BergStepper`: the reference point moves to the last committed one at a reversal of the
    direction of motion; Eq. 2 with the sign fix of `cvts_mbs.elements.friction`). All (n,) arrays,
    displacements relative to x0; nothing is changed."""
    n = x.size
    force = np.empty(n)
    tangent = np.empty(n)
    for i in range(n):
        xi = x[i] - x0[i]
        step = np.sign(xi - x_last[i])
        reference, reference_force = x_ref[i], f_ref[i]
        if step != 0.0 and step == -direction[i]:
            reference, reference_force = x_last[i], f_last[i]
        relative = xi - reference
        sign = 1.0 if relative >= 0.0 else -1.0
        slope_scale = x2[i] * (1.0 - sign * (reference_force / f_max[i]))
        denominator = slope_scale + sign * relative
        span = f_max[i] - sign * reference_force
        force[i] = reference_force + relative / denominator * span
        tangent[i] = slope_scale / denominator**2 * span
    return force, tangent


@njit(cache=True)
def block_matvec(index, blocks, x, out, accumulate):
    """out (+)= B x for a block-diagonal B in a permuted order, each rail (row of x) at once.

    index (n_b, k) mode indices of each block (-1 pads a smaller block), blocks (n_b, k, k), x and out
    (n_rails, n_modes)."""
    n_blocks, size = index.shape
    for r in range(x.shape[0]):
        for b in range(n_blocks):
            for i in range(size):
                row = index[b, i]
                if row < 0:
                    break
                total = 0.0
                for j in range(size):
                    column = index[b, j]
                    if column < 0:
                        break
                    total += blocks[b, i, j] * x[r, column]
                if accumulate:
                    out[r, row] += total
                else:
                    out[r, row] = total


@njit(cache=True)
def contact_force_law(kind, approach, first, second, third):
    """Contact forces (N) and tangents (N/m) at the approaches (m): kind 0 Hertz (`hertz_force`: first
    G, second the series compliance), kind 1 linearised about the static loads (`LinearisedContact`:
    first P0 (N), second k (N/m), third the static approach (m); no loss of contact)."""
    if kind == 0:
        return hertz_force(approach, first, second)
    return first + second * (approach - third), second.copy()


@njit(cache=True)
def solve_contacts(kind, approach0, deflection0, compliance, first, second, third, friction, berg_state,
                   contact_force, friction_force, tolerance_N):
    """Contact forces p (8) and pad friction forces f (2 n_pads) at the end of a step, implicit through the
    track's one-step compliance.

    With the track loads g = [-p of the rail's 4 contacts; f of its pads] per rail, the rail top at the
    contacts and the pad mean displacements move by ``compliance @ g`` (m; one (4 + n_pads) square
    matrix for each rail): the approach is ``approach0 + y_c`` (m) and the pad deflection
    ``deflection0 - y_p`` (m, compression positive), and p = Hertz(approach), f = Berg(deflection).
    Newton on each rail's contacts (4 x 4, with the friction of the iterate), a Jacobi update of the
    friction (its one-step coupling, F_max / x2 times the compliance, is ~1e-3); ``contact_force`` and
    ``friction_force`` hold the start and return the solution, converged to ``tolerance_N``.
    ``berg_state`` (8, 2 n_pads): x0, x_last, f_last, direction, x_ref, f_ref, x2, f_max (`berg_trial`).
    The contact law: ``kind``, ``first``, ``second``, ``third`` as `contact_force_law`.
    Contact order: wheelset j right, left at 2j, 2j + 1; pads of rail 0, then rail 1.
    Returns the iterations taken (-1 if not converged in SOLVE_ITERATIONS), and the contact tangents (8).
    """
    n_pads = deflection0.size // 2
    n_rows = compliance.shape[0]
    load = np.zeros(n_rows)
    approach = np.empty(8)
    deflection = np.empty(2 * n_pads)
    tangent = np.zeros(8)
    for iteration in range(SOLVE_ITERATIONS):
        for rail in range(2):
            for j in range(4):
                load[j] = -contact_force[2 * j + rail]
            for k in range(n_pads):
                load[4 + k] = friction_force[rail * n_pads + k] if friction else 0.0
            moved = compliance @ load
            for j in range(4):
                approach[2 * j + rail] = approach0[2 * j + rail] + moved[j]
            for k in range(n_pads):
                deflection[rail * n_pads + k] = deflection0[rail * n_pads + k] - moved[4 + k]
        force, tangent = contact_force_law(kind, approach, first, second, third)
        largest = 0.0
        for rail in range(2):
            jacobian = np.eye(4)
            residual = np.empty(4)
            for j in range(4):
                residual[j] = contact_force[2 * j + rail] - force[2 * j + rail]
                largest = max(largest, abs(residual[j]))
                for m in range(4):
                    jacobian[j, m] += tangent[2 * j + rail] * compliance[j, m]
            update = np.linalg.solve(jacobian, residual)
            for j in range(4):
                contact_force[2 * j + rail] -= update[j]
        if friction:
            f_new, k_f = berg_trial(deflection, berg_state[0], berg_state[1], berg_state[2], berg_state[3],
                                    berg_state[4], berg_state[5], berg_state[6], berg_state[7])
            for i in range(2 * n_pads):
                residual_f = friction_force[i] - f_new[i]
                largest = max(largest, abs(residual_f))
                friction_force[i] -= residual_f / (1.0 + k_f[i] * compliance[4 + i % n_pads, 4 + i % n_pads])
        if largest <= tolerance_N:
            return iteration + 1, tangent
    return -1, tangent
