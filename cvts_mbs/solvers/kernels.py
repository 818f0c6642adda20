"""Compiled (numba) kernels of the co-simulation's hot path.

The element laws are those of `cvts_mbs.elements` (Hertz with series compliance, `HertzContact`; Berg
friction, `BergStepper`), written here as loops for the per-step contact and pad-friction solve; the
tests hold them to their numpy forms (1e-12). Compiled once per machine and cached (``cache=True``:
next to this file, or in numba's user cache directory where the package folder is not writable).

Units: approaches and deflections m, forces N, stiffnesses N/m, compliances m/N. The linear-algebra
kernels (block, row products and the track step) may reorder their sums (``fastmath``: vectorised
reductions); the element laws keep IEEE order.
"""

import numpy as np
from numba import njit

#: Newton iterations at most of the Hertz approach with series compliance (`HertzContact.ITERATIONS`).
HERTZ_ITERATIONS = 12
#: Newton steps at most of the Winkler beds with series compliance (`WinklerContact.ITERATIONS`).
WINKLER_ITERATIONS = 60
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
def winkler_force(approach, cells, gap, cell_stiffness, compliance):
    """Winkler beds' force F (N) and tangent dF/d(approach) (N/m) of each contact, in series with the
    compliance c (`WinklerContact`): u + c F(u) = d by Newton from u = d, F(u) = s sum_i max(u + r_i - g_i, 0).

    approach d (n,), m; cells r (n, n_cells) the combined profile under the cells, m; gap g (n_cells) the
    wheel's x_i^2 / 2R, m; cell_stiffness s = k dx (n,), N/m; compliance c (n,), m/N."""
    n = approach.size
    force = np.zeros(n)
    tangent = np.zeros(n)
    for i in range(n):
        d, c, s = approach[i], compliance[i], cell_stiffness[i]
        tolerance = 1e-13 * max(abs(d), 1e-12)
        u = d
        for iteration in range(WINKLER_ITERATIONS + 1):
            total = 0.0
            count = 0
            for j in range(gap.size):
                deflection = u + cells[i, j] - gap[j]
                if deflection > 0.0:
                    total += deflection
                    count += 1
            residual = u + c * s * total - d
            if abs(residual) <= tolerance or iteration == WINKLER_ITERATIONS:
                break
            u -= residual / (1.0 + c * s * count)
        force[i] = s * total
        tangent[i] = s * count / (1.0 + c * s * count)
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
def berg_commit(x, state):
    """Accept the displacements x (m) for Berg elements with the (8, n) state of `berg_trial` (x0, x_last,
    f_last, direction, x_ref, f_ref, x2, f_max; updated in place, as `BergStepper.commit`); returns the
    forces (N)."""
    force, _ = berg_trial(x, state[0], state[1], state[2], state[3], state[4], state[5], state[6], state[7])
    for i in range(x.size):
        xi = x[i] - state[0, i]
        step = np.sign(xi - state[1, i])
        if step != 0.0 and step == -state[3, i]:
            state[4, i] = state[1, i]
            state[5, i] = state[2, i]
        if step != 0.0:
            state[3, i] = step
        state[1, i] = xi
        state[2, i] = force[i]
    return force


@njit(cache=True, fastmath=True)
def block_product(row_offsets, row_sizes, column_offsets, column_sizes, columns, x, out, scale, accumulate):
    """out (+)= scale B x for a block-diagonal B (blocks on the diagonal of the block order, not
    necessarily square): block b maps x[:, column_offsets[b] + j] to out[:, row_offsets[b] + i] with
    B_b[i, j] = columns[b, j, i] (each block stored by columns, zero padded to the width, so that the
    inner loop runs over contiguous memory), i < row_sizes[b], j < column_sizes[b]; x and out (2, .):
    both rails in one pass."""
    x0, x1 = x[0], x[1]
    width = columns.shape[2]
    total0 = np.empty(width)
    total1 = np.empty(width)
    for b in range(row_offsets.size):
        row, column = row_offsets[b], column_offsets[b]
        total0[:] = 0.0
        total1[:] = 0.0
        for j in range(column_sizes[b]):
            weight0, weight1 = x0[column + j], x1[column + j]
            entries = columns[b, j]
            for i in range(width):
                total0[i] += entries[i] * weight0
                total1[i] += entries[i] * weight1
        for i in range(row_sizes[b]):
            if accumulate:
                out[0, row + i] += scale * total0[i]
                out[1, row + i] += scale * total1[i]
            else:
                out[0, row + i] = scale * total0[i]
                out[1, row + i] = scale * total1[i]


@njit(cache=True, fastmath=True)
def rows_product(rows, x, out):
    """out = x rows^T for rows (n_rows, n) and x (2, n): each row read once for both rails."""
    x0, x1 = x[0], x[1]
    for k in range(rows.shape[0]):
        row = rows[k]
        total0 = 0.0
        total1 = 0.0
        for i in range(row.size):
            total0 += row[i] * x0[i]
            total1 += row[i] * x1[i]
        out[0, k] = total0
        out[1, k] = total1


@njit(cache=True, fastmath=True)
def rows_load(rows, weights, out, scale):
    """out += scale weights rows for rows (n_rows, n), weights (2, n_rows), out (2, n)."""
    out0, out1 = out[0], out[1]
    for k in range(rows.shape[0]):
        row = rows[k]
        w0, w1 = scale * weights[0, k], scale * weights[1, k]
        for i in range(row.size):
            out0[i] += w0 * row[i]
            out1[i] += w1 * row[i]


@njit(cache=True, fastmath=True)
def outputs_product(rows, coordinates, q, v, a, used, values):
    """values[used[j]] += (r_j . q, r_j . v, r_j . a) with r_j = rows[j, coordinates]: the recorded outputs
    (displacements, velocities, accelerations) of the rows (n_rows, m) that read one state block, whose q, v, a are
    (n,) at the rows' columns ``coordinates`` (n,) (the block's own columns, or a rail's rows in model order at the
    block's coordinates: moving contacts' rows, taken without gathering them first)."""
    for j in range(rows.shape[0]):
        sum_q = 0.0
        sum_v = 0.0
        sum_a = 0.0
        for i in range(coordinates.size):
            c = rows[j, coordinates[i]]
            sum_q += c * q[i]
            sum_v += c * v[i]
            sum_a += c * a[i]
        values[used[j], 0] += sum_q
        values[used[j], 1] += sum_v
        values[used[j], 2] += sum_a


@njit(cache=True, fastmath=True)
def subtract_linear_forces(q, v, modal_c, omega2, damper_shapes, damper_c, out):
    """out -= 2 zeta Omega v + Omega^2 q + D^T c D v: the rails' modal damping and stiffness (diagonal,
    (n,)) and the end dampers (shapes (n_d, n), coefficients c (n_d)), for q, v and out (2, n)."""
    n_rails, n = q.shape
    for k in range(n_rails):
        for i in range(n):
            out[k, i] -= modal_c[i] * v[k, i] + omega2[i] * q[k, i]
    n_d = damper_c.size
    if n_d:
        rates = np.empty((n_rails, n_d))
        rows_product(damper_shapes, v, rates)
        for k in range(n_rails):
            for i in range(n_d):
                rates[k, i] *= damper_c[i]
        rows_load(damper_shapes, rates, out, -1.0)


@njit(cache=True, fastmath=True)
def track_predict(constants, q, v, a, a_previous, aux, static_load, modal_c, omega2, offsets, sizes, stiffness_blocks,
                  inverse_blocks, damper_shapes, damper_rates, woodbury_ut, woodbury_w, rows, aux_base, q_pred, v_pred,
                  a_free, y_free):
    """The track's free generalized-alpha step (no new loads at R, `cvts_mbs.solvers.track`).

    constants = (h, alpha_m, alpha_f, gamma, beta, r, kappa); state q, v, a, aux (n_rails, n) and the accelerations
    a_previous of the step before; the modal damping acts on v - kappa h (3 a_{n+1} - 4 a_n + a_{n-1})
    (`TrackSubstructure`; kappa = 0: on Newmark's v); static_load
    (n_rails, n) gravity and the FD history; modal_c, omega2 (n,) diagonal damping and stiffness;
    stiffness_blocks (k_Z G) and inverse_blocks (of the block part B0 of M_eff) by `block_product`; the
    dampers' shapes D (n_d, n); the Woodbury factors U^T = (B0^-1 D^T)^T (n_d, n) and W (n_d, n_d); rows R (n_R, n).
    With L the load without the dampers, M_eff^-1 (L - D^T c D v_pred) = a0 - U (W D a0 + (I - W D U) c D v_pred),
    a0 = B0^-1 L (U^T L = D a0, B0 symmetric): three products with the dampers' rows instead of four;
    ``damper_rates`` = (I - W D U) diag(c). Fills aux_base, q_pred, v_pred, a_free (2, n) and
    y_free = R (q_pred + h^2 beta r a_free) (2, n_R)."""
    h, alpha_m, alpha_f, gamma, beta, r, kappa = constants
    n_rails, n = q.shape
    for k in range(n_rails):
        for i in range(n):
            base = (alpha_f * a[k, i] - alpha_m * aux[k, i]) / (1 - alpha_m)
            aux_base[k, i] = base
            q_pred[k, i] = q[k, i] + h * v[k, i] + h * h * ((0.5 - beta) * aux[k, i] + beta * base)
            v_pred[k, i] = v[k, i] + h * ((1 - gamma) * aux[k, i] + gamma * base)
    load = static_load.copy()
    for k in range(n_rails):
        for i in range(n):
            load[k, i] -= modal_c[i] * (v_pred[k, i] + kappa * h * (4.0 * a[k, i] - a_previous[k, i])) \
                + omega2[i] * q_pred[k, i]
    n_d = damper_rates.shape[0]
    block_product(offsets, sizes, offsets, sizes, stiffness_blocks, q_pred, load, -1.0, True)
    block_product(offsets, sizes, offsets, sizes, inverse_blocks, load, a_free, 1.0, False)
    if n_d:
        rates = np.empty((n_rails, n_d))
        projected = np.empty((n_rails, n_d))
        rows_product(damper_shapes, v_pred, rates)
        rows_product(damper_shapes, a_free, projected)
        corrected = np.zeros((n_rails, n_d))
        for k in range(n_rails):
            for i in range(n_d):
                total = 0.0
                for j in range(n_d):
                    total += woodbury_w[i, j] * projected[k, j] + damper_rates[i, j] * rates[k, j]
                corrected[k, i] = total
        rows_load(woodbury_ut, corrected, a_free, -1.0)
    moved = np.empty((n_rails, n))
    for k in range(n_rails):
        for i in range(n):
            moved[k, i] = q_pred[k, i] + h * h * beta * r * a_free[k, i]
    rows_product(rows, moved, y_free)


@njit(cache=True, fastmath=True)
def track_rates(q, v, load, modal_c, omega2, damper_shapes, damper_c, rows, loads, a):
    """Accelerations (2, n) of the rails at (q, v) for an explicit stage: a = load - 2 zeta Omega v
    - Omega^2 q - D^T c D v + g R, with ``load`` (2, n) gravity and the pads' FD force, the dampers
    (n_d, n) with c (n_d), the rows R (n_R, n) and their loads g (2, n_R)."""
    a[:, :] = load
    subtract_linear_forces(q, v, modal_c, omega2, damper_shapes, damper_c, a)
    rows_load(rows, loads, a, 1.0)


@njit(cache=True, fastmath=True)
def track_stage(h_step, q, v, stage_q_rate, stage_v_rate, gravity, zener_base, zener_gain, offsets, sizes, z_offsets,
                z_sizes, projection, spreading, modal_c, omega2, damper_shapes, damper_c, rows, q_stage, v_stage, y,
                load):
    """An explicit stage's state of the rails, q + h_step q_rate and v + h_step v_rate (2, n; into q_stage,
    v_stage), its displacements at R (into y, (2, n_R)) and its load without the R loads (into ``load``):
    gravity and the pads' FD force -V L (base + gain V^T q) (`ZenerStepper.affine`; V^T by ``projection``,
    V L by ``spreading`` in the layout of `block_product`)."""
    n_rails, n = q.shape
    for k in range(n_rails):
        for i in range(n):
            q_stage[k, i] = q[k, i] + h_step * stage_q_rate[k, i]
            v_stage[k, i] = v[k, i] + h_step * stage_v_rate[k, i]
            load[k, i] = gravity[k, i]
    rows_product(rows, q_stage, y)
    n_z = zener_gain.size // n_rails
    z = np.zeros((n_rails, n_z))
    block_product(z_offsets, z_sizes, offsets, sizes, projection, q_stage, z, 1.0, False)
    for k in range(n_rails):
        for i in range(n_z):
            z[k, i] = zener_base[k * n_z + i] + zener_gain[k * n_z + i] * z[k, i]
    block_product(offsets, sizes, z_offsets, z_sizes, spreading, z, load, -1.0, True)


@njit(cache=True, fastmath=True)
def track_accept(constants, loads, load_response_t, aux_base, q_pred, v_pred, a_free, q, v, a, a_previous, aux):
    """Finish the step under the loads g (n_rails, n_R): a = a_free + S g (S^T (n_R, n) given), and the
    new q, v, aux, with the step's old a into a_previous (in place)."""
    h, alpha_m, alpha_f, gamma, beta, r, kappa = constants
    a_previous[:, :] = a
    a[:, :] = a_free
    rows_load(load_response_t, loads, a, 1.0)
    n_rails, n = q.shape
    for k in range(n_rails):
        for i in range(n):
            aux[k, i] = aux_base[k, i] + r * a[k, i]
            q[k, i] = q_pred[k, i] + h * h * beta * r * a[k, i]
            v[k, i] = v_pred[k, i] + h * gamma * r * a[k, i]


@njit(cache=True)
def contact_force_law(kind, approach, first, second, third, cells, gap):
    """Contact forces (N) and tangents (N/m) at the approaches (m): kind 0 Hertz (`hertz_force`: first
    G, second the series compliance), kind 1 linearised about the static loads (`LinearisedContact`:
    first P0 (N), second k (N/m), third the static approach (m); no loss of contact), kind 2 the Winkler
    beds (`winkler_force`: first the cell stiffness k dx (N/m), second the series compliance, the cells'
    profile ``cells`` (8, n_cells) and gaps ``gap`` (n_cells), m; unused by the point laws)."""
    if kind == 0:
        return hertz_force(approach, first, second)
    if kind == 2:
        return winkler_force(approach, cells, gap, first, second)
    return first + second * (approach - third), second.copy()


@njit(cache=True)
def solve_small(matrix, rhs):
    """x with matrix x = rhs for a small dense system (Gaussian elimination with partial pivoting; the
    arguments are overwritten)."""
    n = rhs.size
    for column in range(n):
        pivot = column
        for row in range(column + 1, n):
            if abs(matrix[row, column]) > abs(matrix[pivot, column]):
                pivot = row
        if pivot != column:
            for j in range(n):
                matrix[column, j], matrix[pivot, j] = matrix[pivot, j], matrix[column, j]
            rhs[column], rhs[pivot] = rhs[pivot], rhs[column]
        for row in range(column + 1, n):
            factor = matrix[row, column] / matrix[column, column]
            for j in range(column, n):
                matrix[row, j] -= factor * matrix[column, j]
            rhs[row] -= factor * rhs[column]
    for row in range(n - 1, -1, -1):
        total = rhs[row]
        for j in range(row + 1, n):
            total -= matrix[row, j] * rhs[j]
        rhs[row] = total / matrix[row, row]
    return rhs


@njit(cache=True)
def solve_contacts(kind, approach0, deflection0, compliance, first, second, third, cells, gap, friction, berg_state,
                   contact_force, friction_force, tolerance_N, implicit=True):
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
    The contact law: ``kind``, ``first``, ``second``, ``third``, ``cells``, ``gap`` as `contact_force_law`.
    Contact order: wheelset j right, left at 2j, 2j + 1; pads of rail 0, then rail 1.
    Not ``implicit`` (an explicit stage): the forces at approach0 and deflection0 themselves.
    Returns the iterations taken (-1 if not converged in SOLVE_ITERATIONS), and the contact tangents (8).
    """
    if not implicit:
        force, tangent = contact_force_law(kind, approach0, first, second, third, cells, gap)
        contact_force[:] = force
        if friction:
            f_new, _ = berg_trial(deflection0, berg_state[0], berg_state[1], berg_state[2], berg_state[3],
                                  berg_state[4], berg_state[5], berg_state[6], berg_state[7])
            friction_force[:] = f_new
        return 1, tangent
    n_pads = deflection0.size // 2
    n_rows = compliance.shape[0]
    load = np.zeros(n_rows)
    approach = np.empty(8)
    deflection = np.empty(2 * n_pads)
    tangent = np.zeros(8)
    jacobian = np.empty((4, 4))
    residual = np.empty(4)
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
        force, tangent = contact_force_law(kind, approach, first, second, third, cells, gap)
        largest = 0.0
        for rail in range(2):
            for j in range(4):
                residual[j] = contact_force[2 * j + rail] - force[2 * j + rail]
                largest = max(largest, abs(residual[j]))
                for m in range(4):
                    jacobian[j, m] = (1.0 if j == m else 0.0) + tangent[2 * j + rail] * compliance[j, m]
            update = solve_small(jacobian, residual)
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


@njit(cache=True)
def vehicle_forces(q, v, rows, rate_rows, secondary_k, secondary_c, primary_gain, primary_base, primary_friction,
                   primary_state, gravity, load_rows, vehicle_stiffness, irregularity, rail_top, deflection0,
                   compliance, kind, first, second, third, cells, gap, friction, berg_state, contact_force,
                   friction_force, tolerance_N, out, deflections, implicit):
    """Generalized forces on the vehicle's coordinates (`cvts_mbs.solvers.time_domain.VehicleSide.load`)
    at the trial state (q, v) of the co-simulation, with the contacts and pad friction solved through the
    track's one-step compliance (`solve_contacts`).

    rows (n_s + n_p + 8, n_side): secondary, primary and the wheel part of the contacts; rate_rows
    (n_s, n_side); secondary k (N/m), c (N s/m); primary FD Zener as the affine law of the step
    ``primary_base + primary_gain x`` (N, N/m) plus, with ``primary_friction``, Berg (``primary_state`` as
    ``berg_state``); gravity (n_side), load_rows (n_side, n_s + n_p + 8) = -rows^T, the vehicle's
    coupling stiffness (9, 9) on the first 9 coordinates; irregularity and rail_top (8) at the contacts,
    m; the rest as `solve_contacts` (``implicit`` False: an explicit stage). Fills ``out`` (n_side) and ``deflections`` (n_s + n_p + 8: secondary,
    primary, contact approach from the wheels and input); returns the iterations (-1: not converged, -2: a
    non-finite input or state)."""
    n_s = secondary_k.size
    n_p = primary_gain.size
    side = rows @ q
    rate = rate_rows @ v
    element = np.empty(n_s + n_p + 8)
    for i in range(n_s):
        element[i] = secondary_k[i] * side[i] + secondary_c[i] * rate[i]
    primary = side[n_s:n_s + n_p].copy()
    for i in range(n_p):
        element[n_s + i] = primary_base[i] + primary_gain[i] * primary[i]
    if primary_friction:
        f_berg, _ = berg_trial(primary, primary_state[0], primary_state[1], primary_state[2], primary_state[3],
                               primary_state[4], primary_state[5], primary_state[6], primary_state[7])
        for i in range(n_p):
            element[n_s + i] += f_berg[i]
    approach0 = np.empty(8)
    for k in range(8):
        approach0[k] = side[n_s + n_p + k] + irregularity[k] + rail_top[k]
    if not (np.all(np.isfinite(approach0)) and np.all(np.isfinite(element[:n_s + n_p]))):
        return -2
    iterations, _ = solve_contacts(kind, approach0, deflection0, compliance, first, second, third, cells, gap, friction,
                                   berg_state, contact_force, friction_force, tolerance_N, implicit)
    for k in range(8):
        element[n_s + n_p + k] = contact_force[k]
    for i in range(side.size):
        deflections[i] = side[i]
    for k in range(8):
        deflections[n_s + n_p + k] = approach0[k]
    result = gravity + load_rows @ element
    result[:9] -= vehicle_stiffness @ q[:9]
    out[:] = result
    return iterations
