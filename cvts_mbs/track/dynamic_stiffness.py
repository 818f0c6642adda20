"""Exact frequency-domain Timoshenko track models: the references for the reduced (modal) rail models.

Planar vertical bending, harmonic time dependence e^{iωt}, x along the rail. Per section: deflection
``w`` (m, up), rotation ``ψ`` (rad, positive like dw/dx, as in `cvts_mbs.modal.beam`), bending moment
``M = EI ψ'`` (N m) and shear force ``Q = κGA (w' − ψ)`` (N). Without load the Timoshenko equations
are::

    κGA (w'' − ψ') + (ρA ω² − k_f) w = 0,      EI ψ'' + κGA (w' − ψ) + ρI ω² ψ = 0,

with k_f (N/m²) an optional continuous foundation. As a first-order system z' = A z in z = (w, ψ, M, Q)::

    A = [[0, 1, 0, 1/κGA], [0, 0, 1/EI, 0], [0, −ρIω², 0, −1], [−(ρAω² − k_f), 0, 0, 0]].

Its eigenvalues are ±√s1, ±√s2 with s the roots of the bi-quadratic dispersion relation
s² + b s + c = 0, b = ρIω²/EI + (ρAω² − k_f)/κGA, c = (ρAω² − k_f)(ρIω² − κGA)/(κGA EI). For the
free rail, below the second cut-off ω_c = √(κGA/ρI) one pair is evanescent (s > 0) and one propagates
(s < 0); above it both propagate; at ω_c one pair passes through s = 0, and at ω → 0 all four
eigenvalues meet at 0. Material loss: E → E(1 + iη) and G → G(1 + iη) (constant Poisson ratio).

Every quantity is computed in units of a reference length l (the element or the bay): x = l ξ and
z̃ = (w, l ψ, l² M/EI, l³ Q/EI), so that Ã = [[0, 1, 0, a], [0, 0, 1, 0], [0, −r, 0, −1], [−Ω⁴, 0, 0, 0]]
with a = EI/(κGA l²) = φ/12, r = ρIω² l²/EI and Ω⁴ = (ρAω² − k_f) l⁴/EI.

Transfer matrix (`_transfer`): the characteristic polynomial of Ã is even, so
exp(Ãξ) = C(B) + S(B) Ã with B = Ã², C(s) = cosh(ξ√s), S(s) = sinh(ξ√s)/√s (entire in s), and
(B − s1)(B − s2) = 0 gives C(B) = C(s2) + C[s1, s2](B − s2) (Newton form; C[s1, s2] the divided
difference, = C'(s) when s1 = s2). C[s1, s2] = (ξ²/2) shc(σ) shc(δ), shc(z) = sinh(z)/z,
σ, δ = (√s1 ± √s2) ξ/2, has no cancellation; S[s1, s2] is summed as a Taylor series while
|s| ξ² <= 4 and taken as a plain difference quotient above (where s1 and s2 are well apart for a beam
without foundation: |s1 − s2| >= (1 − κG/E) max|s|, 0.85 for CHN60). The formula is exact at ω = 0,
at the cut-off and everywhere between; it grows like e^{|Re √s| ξ}. (Elements therefore take no
foundation; the foundation enters only the wave solutions.)

Element (`element_stiffness`): the nodal forces over the nodal displacements of a basis of solutions,
K = F D⁻¹. While every |Re √s| l <= 6 the basis is the transfer matrix about the element centre
(rounding grows at most by e^6 ≈ 400); for longer elements each wave pair is taken separately, the
decaying pairs as e^{−√s x} and e^{−√s (l − x)} (both <= 1 on the element): this stays conditioned
for any length.

Infinite rail on periodic point supports (`PeriodicRail`): the transfer matrix of one bay (span and
support), its eigenvalues (Floquet multipliers ρ, ρ = e^{γ} per bay) and eigenvectors; the response to
a point force is the pair of waves decaying away on each side, matched by the force jump ΔQ = −F.
A wave with |ρ| = 1 (lossless pass band) goes the way its energy flux points (group velocity).
"""

import dataclasses
import math

import numpy as np

from .. import checks
from ..errors import InputError
from ..modal.rails import load_rail

#: |Re √s| l above which an element is built from decaying exponentials instead of the transfer matrix.
_LONG_ELEMENT = 6.0
#: |s| ξ² up to which the divided difference of sinh(ξ√s)/√s is summed as a series, and its terms:
#: the n-th term is below n 4^(n−1)/(2n+1)!, so 14 terms leave < 1e-20.
_SERIES_LIMIT, _SERIES_TERMS = 4.0, 14
#: |log|ρ|| per bay below which a wave counts as propagating (its direction is then set by its flux).
_PROPAGATING = 1e-7

END_CONDITIONS = ("free", "pinned", "clamped", "periodic", "continuous")


# --------------------------------------------------------------------------------------------------
# Beam data
# --------------------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class TimoshenkoBeam:
    """Uniform Timoshenko beam (one bending plane), SI units.

    Parameters
    ----------
    bending_stiffness_N_m2 : EI, N m²
    shear_stiffness_N : κGA, N
    mass_per_length_kg_m : ρA, kg/m
    rotary_inertia_kg_m : ρI, kg m
    loss_factor : η >= 0: E and G become E(1 + iη), G(1 + iη). A modal damping ratio ζ corresponds
        to η = 2ζ at resonance.
    """

    bending_stiffness_N_m2: float
    shear_stiffness_N: float
    mass_per_length_kg_m: float
    rotary_inertia_kg_m: float
    loss_factor: float = 0.0

    def __post_init__(self):
        for name in ("bending_stiffness_N_m2", "shear_stiffness_N", "mass_per_length_kg_m", "rotary_inertia_kg_m"):
            object.__setattr__(self, name, float(checks.positive(name, getattr(self, name))))
        object.__setattr__(self, "loss_factor", float(checks.non_negative("loss_factor", self.loss_factor)))

    @classmethod
    def from_rail(cls, profile="chn60", loss_factor=0.0):
        """Vertical bending of a rail file (`load_rail`); ρ = mass per length / area, as the beam rail
        of `cvts_mbs.modal.beam` takes it."""
        section = load_rail(profile)
        density = section.mass_per_length_kg_m / section.area_m2
        return cls(section.youngs_modulus_Pa * section.second_moment_vertical_m4,
                   section.shear_coefficient_vertical * section.shear_modulus_Pa * section.area_m2,
                   section.mass_per_length_kg_m, density * section.second_moment_vertical_m4, loss_factor)

    @property
    def complex_bending_stiffness(self):
        """EI (1 + iη), N m²."""
        return self.bending_stiffness_N_m2 * (1 + 1j * self.loss_factor)

    @property
    def cut_off_hz(self):
        """Second cut-off frequency √(κGA/ρI)/(2π), Hz (lossless values)."""
        return math.sqrt(self.shear_stiffness_N / self.rotary_inertia_kg_m) / (2 * math.pi)


def simply_supported_frequency_hz(beam, span_m, mode=1):
    """Natural frequency of a simply supported Timoshenko span, lower (bending) branch, Hz.

    The modes are w = sin(kx), ψ = cos(kx), k = nπ/L, exactly; the frequency equation (the dispersion
    relation at s = −k²) is ρAρI ω⁴ − (κGA ρI k² + ρA EI k² + ρA κGA) ω² + κGA EI k⁴ = 0 (lossless
    values). With L the support spacing and n = 1 this is the pinned–pinned frequency of the rail.
    """
    span = float(checks.positive("span_m", span_m))
    if int(mode) != mode or mode < 1:
        raise InputError(f"mode: must be an integer >= 1, got {mode!r}")
    k2 = (mode * math.pi / span) ** 2
    ei, kga, rho_a, rho_i = (beam.bending_stiffness_N_m2, beam.shear_stiffness_N, beam.mass_per_length_kg_m,
                             beam.rotary_inertia_kg_m)
    b = kga * rho_i * k2 + rho_a * ei * k2 + rho_a * kga
    c = kga * ei * k2**2
    omega2 = 2 * c / (b + math.sqrt(b * b - 4 * rho_a * rho_i * c))  # smaller root, no cancellation
    return math.sqrt(omega2) / (2 * math.pi)


# --------------------------------------------------------------------------------------------------
# Scaled first-order system and its transfer matrix
# --------------------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class _Scaled:
    """Ã and its dispersion roots in units of ``length``, per frequency (leading axis n_f)."""

    length: float
    bending: complex          # EI (1 + iη), N m²
    shear: complex            # a = EI/(κGA l²)
    rotary: np.ndarray        # r = ρIω² l²/EI
    inertia: np.ndarray       # Ω⁴ = (ρAω² − k_f) l⁴/EI
    s: np.ndarray             # (n_f, 2) roots of s² + b s + c, dimensionless (s l²)
    matrix: np.ndarray        # (n_f, 4, 4) Ã
    square: np.ndarray        # (n_f, 4, 4) Ã²

    def take(self, mask):
        return dataclasses.replace(self, rotary=self.rotary[mask], inertia=self.inertia[mask], s=self.s[mask],
                                   matrix=self.matrix[mask], square=self.square[mask])


def _scaled(beam, omega, length, foundation=0.0):
    """The scaled system for circular frequencies ``omega`` (n_f,) and a foundation k_f (N/m², (n_f,))."""
    bending = beam.complex_bending_stiffness
    shear = bending / (beam.shear_stiffness_N * (1 + 1j * beam.loss_factor) * length**2)
    rotary = beam.rotary_inertia_kg_m * omega**2 * length**2 / bending + 0j
    inertia = (beam.mass_per_length_kg_m * omega**2 - foundation) * length**4 / bending + 0j
    s = np.stack(_biquadratic_roots(rotary + shear * inertia, inertia * (shear * rotary - 1)), axis=-1)
    n = len(omega)
    matrix = np.zeros((n, 4, 4), complex)
    matrix[:, 0, 1] = matrix[:, 1, 2] = 1.0
    matrix[:, 0, 3] = shear
    matrix[:, 2, 1] = -rotary
    matrix[:, 2, 3] = -1.0
    matrix[:, 3, 0] = -inertia
    return _Scaled(length, bending, shear, rotary, inertia, s, matrix, matrix @ matrix)


def _biquadratic_roots(b, c):
    """Both roots of s² + b s + c = 0 (complex arrays), the second as c/q to avoid cancellation."""
    root = np.sqrt(b * b - 4 * c)
    root = np.where((np.conj(b) * root).real >= 0, root, -root)
    q = -(b + root) / 2
    nonzero = q != 0
    return q, np.where(nonzero, c / np.where(nonzero, q, 1), 0)


def _shc(z):
    """sinh(z)/z, entire (series below |z| = 1e-3, where the next term is < 1e-22)."""
    z = np.asarray(z, complex)
    small = np.abs(z) < 1e-3
    safe = np.where(small, 1.0, z)
    return np.where(small, 1 + z * z / 6 * (1 + z * z / 20), np.sinh(safe) / safe)


def _shc_sqrt_divided(u1, u2):
    """Divided difference F[u1, u2] of F(u) = shc(√u) = Σ u^n/(2n+1)! (any u1, u2; F'(u) if equal)."""
    u1, u2 = np.broadcast_arrays(np.asarray(u1, complex), np.asarray(u2, complex))
    result = np.empty(u1.shape, complex)
    series = np.maximum(np.abs(u1), np.abs(u2)) <= _SERIES_LIMIT
    a, b = u1[series], u2[series]
    total, complete, power = np.zeros(a.shape, complex), np.ones(a.shape, complex), np.ones(a.shape, complex)
    for n in range(1, _SERIES_TERMS + 1):  # complete = h_{n-1}(a, b) = Σ_k a^k b^(n-1-k)
        total += complete / math.factorial(2 * n + 1)
        power = power * b
        complete = a * complete + power
    result[series] = total
    a, b = u1[~series], u2[~series]
    result[~series] = (_shc(np.sqrt(a)) - _shc(np.sqrt(b))) / (a - b)
    return result


def _transfer(system, xi):
    """exp(Ã ξ): the scaled transfer matrix over the distances ξ l, shape (n_f, n_xi, 4, 4).

    Parameters
    ----------
    system : `_Scaled`
    xi : (n_xi,) dimensionless distances (any sign), or (n_f, n_xi)
    """
    xi = np.broadcast_to(np.asarray(xi, float), (len(system.s), np.shape(xi)[-1]))
    s1, s2 = system.s[:, :1], system.s[:, 1:]
    mu1, mu2 = np.sqrt(s1), np.sqrt(s2)
    c0 = np.cosh(mu2 * xi)
    s0 = xi * _shc(mu2 * xi)
    c1 = xi**2 / 2 * _shc((mu1 + mu2) * xi / 2) * _shc((mu1 - mu2) * xi / 2)
    s1_divided = xi**3 * _shc_sqrt_divided(s1 * xi**2, s2 * xi**2)
    eye = np.eye(4)
    shifted = system.square[:, None] - s2[:, :, None, None] * eye
    even = c0[..., None, None] * eye + c1[..., None, None] * shifted
    odd = s0[..., None, None] * eye + s1_divided[..., None, None] * shifted
    return even + odd @ system.matrix[:, None]


def _with_support(transfer, jump):
    """J T for a point support of scaled stiffness ``jump`` (n_f,): Q̃ increases by jump · w̃."""
    result = transfer.copy()
    result[:, 3] += jump[:, None] * transfer[:, 0]
    return result


def _physical_stiffness(scaled_stiffness, bending, length):
    """Nodal stiffness (…, 2m, 2m) in N/m, N, N m from the scaled one (DOF pairs (w, l ψ))."""
    size = scaled_stiffness.shape[-1]
    factor = np.tile([1.0, length], size // 2)
    return bending / length**3 * factor[:, None] * scaled_stiffness * factor[None, :]


# --------------------------------------------------------------------------------------------------
# Exact element
# --------------------------------------------------------------------------------------------------

def element_stiffness(beam, freq_hz, length_m):
    """Exact dynamic stiffness matrix of a uniform Timoshenko beam element.

    Parameters
    ----------
    beam : `TimoshenkoBeam`
    freq_hz : array_like (n_f,), Hz, >= 0 (at 0 the static Timoshenko stiffness)
    length_m : float, element length, m

    Returns
    -------
    numpy.ndarray, complex, shape (n_f, 4, 4), DOFs (w1, ψ1, w2, ψ2): nodal forces and moments
        (N, N m) per nodal displacement and rotation, as `cvts_mbs.modal.beam.timoshenko_element_matrices`
        (K − ω² M of a fine FE mesh of the element converges to it).
    """
    omega = 2 * np.pi * _frequencies(freq_hz)
    length = float(checks.positive("length_m", length_m))
    system = _scaled(beam, omega, length)
    mu = np.sqrt(system.s)
    long = np.abs(mu.real).max(axis=1) > _LONG_ELEMENT
    scaled = np.empty((len(omega), 4, 4), complex)
    if np.any(~long):
        scaled[~long] = _stiffness_from_transfer(system.take(~long))
    if np.any(long):
        scaled[long] = _stiffness_from_waves(system.take(long), mu[long])
    return _physical_stiffness(scaled, system.bending, length)


def _nodal(states_start, states_end):
    """(D, F) from solution states (n, 4 states, n_sol) at ξ = 0 and 1: displacements (w, ψ̃) at both
    ends and the forces on the element there, (−Q̃, −M̃) at the start, (Q̃, M̃) at the end."""
    displacement = np.concatenate([states_start[:, :2], states_end[:, :2]], axis=1)
    force = np.stack([-states_start[:, 3], -states_start[:, 2], states_end[:, 3], states_end[:, 2]], axis=1)
    return displacement, force


def _solve_stiffness(displacement, force):
    """K̃ = F D⁻¹, batched."""
    return np.linalg.solve(displacement.swapaxes(-1, -2), force.swapaxes(-1, -2)).swapaxes(-1, -2)


def _stiffness_from_transfer(system):
    """Scaled element stiffness from the transfer matrix about the element centre (basis T(ξ − ½))."""
    transfer = _transfer(system, np.array([-0.5, 0.5]))
    return _solve_stiffness(*_nodal(transfer[:, 0], transfer[:, 1]))


def _stiffness_from_waves(system, mu):
    """Scaled element stiffness with each wave pair in its own basis: decaying exponentials for a pair
    with Re √s > `_LONG_ELEMENT`, else its 2x2 transfer matrix about the centre.

    Within pair j, w' = g ψ̃ and ψ̃' = h w with g = 1 − a (s + r), h = s + a Ω⁴ (g h = s), M̃ = h w and
    Q̃ = −(s + r) ψ̃; its exponential solutions are (w, ψ̃) = (λ, h) e^{λξ}, λ = ±√s.
    """
    states = np.empty((2, len(mu), 4, 4), complex)  # the four solutions' states at ξ = 0 and ξ = 1
    for j in range(2):
        s, m = system.s[:, j], mu[:, j]  # principal root: Re m >= 0
        g = 1 - system.shear * (s + system.rotary)
        h = s + system.shear * system.inertia
        decaying = m.real > _LONG_ELEMENT
        half = np.where(decaying, 0, m) / 2  # cosh only on the short pairs
        cosh, sinh = np.cosh(half), 0.5 * _shc(half)  # C(ξ − ½), and S(ξ − ½) = ∓ sinh at ξ = 0, 1
        fall = np.exp(-m)  # |e^{−√s}| <= 1
        for at, side, (from_start, from_end) in ((0, -1, (1, fall)), (1, 1, (fall, 1))):
            # decaying: e^{−√s ξ} (λ = −√s) and e^{−√s (1 − ξ)} (λ = √s); short: columns of the pair's
            # transfer matrix [[C, g S], [h S, C]] about the centre
            w = (np.where(decaying, -m * from_start, cosh),
                 np.where(decaying, m * from_end, side * g * sinh))
            psi = (np.where(decaying, h * from_start, side * h * sinh),
                   np.where(decaying, h * from_end, cosh))
            for column, (w_k, psi_k) in zip((2 * j, 2 * j + 1), zip(w, psi)):
                states[at, :, :, column] = np.stack([w_k, psi_k, h * w_k, -(s + system.rotary) * psi_k], axis=1)
    return _solve_stiffness(*_nodal(states[0], states[1]))


# --------------------------------------------------------------------------------------------------
# Waves of infinite and semi-infinite rails
# --------------------------------------------------------------------------------------------------

def _split_waves(growth, vectors, bending):
    """Indices (n_f, 2) of the waves going to +x and to −x.

    ``growth`` (n_f, 4) is log|ρ| per bay (or Re λ): negative decays towards +x. Where
    |growth| < `_PROPAGATING` the wave propagates and its time-averaged energy flux
    −½ ω Im(Q w̄ + M ψ̄) (sign only, from the scaled eigenvectors (n_f, 4, 4)) gives the direction.
    """
    w, psi, moment, shear = vectors[:, 0], vectors[:, 1], vectors[:, 2], vectors[:, 3]
    flux = -(bending * (shear * np.conj(w) + moment * np.conj(psi))).imag
    key = np.where(np.abs(growth) > _PROPAGATING, growth, -0.5 * _PROPAGATING * np.sign(flux))
    order = np.argsort(key, axis=1)
    return order[:, :2], order[:, 2:]


def _columns(vectors, index):
    """vectors[f, :, index[f, k]] as (n_f, 4, 2)."""
    return np.take_along_axis(vectors, index[:, None, :], axis=2)


def _end_stiffness(waves, bending, length):
    """Dynamic stiffness (n_f, 2, 2) of a semi-infinite part at its start, from its two waves (n_f, 4, 2)
    at that section: nodal forces (−Q, −M) per (w, ψ) (N/m, N, N m)."""
    displacement, force = waves[:, :2], -waves[:, [3, 2]]
    return _physical_stiffness(_solve_stiffness(displacement, force), bending, length)


_MIRROR = np.diag([1.0, -1.0])


def _mirrored(stiffness):
    """The same semi-infinite part seen from the other side (x → −x flips ψ and Q)."""
    return _MIRROR @ stiffness @ _MIRROR


def _continuous_end_stiffness(beam, omega, foundation, length):
    """Semi-infinite Timoshenko beam on a continuous foundation k_f (n_f,), N/m², extending to +x."""
    system = _scaled(beam, omega, length, foundation)
    growth, vectors = np.linalg.eig(system.matrix)
    right, _ = _split_waves(growth.real, vectors, system.bending)
    return _end_stiffness(_columns(vectors, right), system.bending, length)


class PeriodicRail:
    """Infinite rail on identical point supports at x = n d (n integer): exact, by Floquet waves.

    Parameters
    ----------
    beam : `TimoshenkoBeam`
    freq_hz : array_like (n_f,), Hz, >= 0 (0: the static solution, e.g. `cvts_mbs.track.influence`)
    spacing_m : d, m
    support_stiffness : complex support stiffness per support, N/m: a callable of ``freq_hz``
        (e.g. ``FractionalZener.complex_stiffness``), an array (n_f,) or (n_f, 1), or a scalar
        (see `support_stiffness` for a sleeper on ballast)
    """

    def __init__(self, beam, freq_hz, spacing_m, support_stiffness):
        self.beam = beam
        self.freq_hz = _frequencies(freq_hz)
        self.spacing_m = float(checks.positive("spacing_m", spacing_m))
        self.support_stiffness = _stiffness_values("support_stiffness", support_stiffness, self.freq_hz, 1)[:, 0]
        self._system = _scaled(beam, 2 * np.pi * self.freq_hz, self.spacing_m)
        self._jump = self.support_stiffness * self.spacing_m**3 / self._system.bending

    def bloch_exponents(self):
        """γ (n_f, 2) of the two waves going to +x, ρ = e^γ per bay (Re γ <= 0, ascending). The decay
        of a wave in dB/m is −20 log10(e) Re γ / d."""
        waves = self._waves(0.0)
        return np.sort_complex(np.log(waves[1]))

    def receptance(self, force_position_m, response_positions_m):
        """Vertical receptance w(x)/F, m/N, shape (n_f, n_x), for a unit force at ``force_position_m``.

        Positions are measured from a support (supports at n d); any real values.
        """
        d = self.spacing_m
        force = float(checks.as_finite_array("force_position_m", force_position_m))
        x = np.atleast_1d(checks.as_finite_array("response_positions_m", response_positions_m))
        if x.ndim != 1:
            raise InputError(f"response_positions_m: must be a scalar or 1-D, got shape {x.shape}")
        start = force / d - math.floor(force / d)  # ξ_F in [0, 1): the force lies ξ_F d past a support
        if start >= 1.0:
            start = 0.0
        right, rho_right, left, rho_left = self._waves(start)
        jump = np.zeros((len(self.freq_hz), 4), complex)
        jump[:, 3] = -d**3 / self._system.bending  # ΔQ̃ = −F d³/EI for F = 1 N
        amplitudes = np.linalg.solve(np.concatenate([right, -left], axis=2), jump[..., None])[..., 0]
        ahead = (x - force) / d
        result = np.empty((len(self.freq_hz), len(x)), complex)
        forward = ahead >= 0
        for mask, waves, rho, coefficients, sign in ((forward, right, rho_right, amplitudes[:, :2], 1),
                                                     (~forward, left, 1 / rho_left, amplitudes[:, 2:], -1)):
            if not np.any(mask):
                continue
            distance = sign * ahead[mask]
            bays = np.floor(distance)
            rows = self._path_rows(start, distance - bays, sign)  # (n_f, n_x, 4)
            projected = np.einsum("fxk,fkj->fxj", rows, waves)
            decayed = coefficients[:, None, :] * rho[:, None, :] ** bays[None, :, None]  # ρ^n per wave
            result[:, mask] = np.sum(projected * decayed, axis=2)
        return result

    def ring_receptance(self, n_bays, force_position_m, response_positions_m, tolerance=1e-10):
        """Vertical receptance of a ring rail of ``n_bays`` bays (circumference L = n d) on these supports,
        m/N, shape (n_f, n_x): exact.

        The support grid is invariant under a shift by L, so the ring is the infinite rail loaded at
        x_F + m L for every integer m: w(x) = sum_m receptance(x_F, x - m L). The images are summed while
        the least-decaying Floquet wave, |rho|^(n |m|), exceeds ``tolerance`` (the sum converges only with
        loss: a lossless pass band makes the ring resonate, and gives `InputError`). The difference from
        `receptance` is the ring's end effect: the waves that come round it.
        """
        n = int(checks.positive("n_bays", n_bays))
        decay = np.abs(np.exp(self.bloch_exponents())).max()
        if decay >= 1.0 - 1e-12:
            raise InputError("support_stiffness: a ring needs loss (rail loss factor or complex support "
                             "stiffness): a propagating wave without decay makes its image sum diverge")
        images = int(np.ceil(np.log(float(checks.positive("tolerance", tolerance))) / (n * np.log(decay)))) + 1
        x = np.atleast_1d(checks.as_finite_array("response_positions_m", response_positions_m))
        shifts = n * self.spacing_m * np.arange(-images, images + 1)
        every = self.receptance(force_position_m, (x[None, :] - shifts[:, None]).ravel())
        return every.reshape(len(self.freq_hz), shifts.size, x.size).sum(axis=1)

    def _waves(self, start):
        """Waves at the section ξ_F = ``start`` (just past a support if 0): (right (n_f, 4, 2),
        ρ_right (n_f, 2), left, ρ_left) from the bay transfer T(ξ_F) J T(1 − ξ_F)."""
        parts = _transfer(self._system, np.array([start, 1.0 - start]))
        bay = parts[:, 0] @ _with_support(parts[:, 1], self._jump)
        rho, vectors = np.linalg.eig(bay)
        right, left = _split_waves(np.log(np.abs(rho)), vectors, self._system.bending)
        return (_columns(vectors, right), np.take_along_axis(rho, right, 1),
                _columns(vectors, left), np.take_along_axis(rho, left, 1))

    def _path_rows(self, start, xi, sign):
        """Row w of the transfer matrix from the section ξ_F (just past its support) over ξ d forwards
        (sign +1) or backwards (−1), crossing the support in between if reached: (n_f, n_xi, 4)."""
        to_support = 1.0 - start if sign > 0 else start
        crossing = xi >= to_support if sign > 0 else (xi >= to_support) & (xi > 0)
        rows = _transfer(self._system, sign * xi)[:, :, 0]
        if np.any(crossing):
            # across the support: J = I + jump e_Q e_w^T forwards, J⁻¹ = I − jump e_Q e_w^T backwards
            first = _with_support(_transfer(self._system, np.array([sign * to_support]))[:, 0], sign * self._jump)
            rest = _transfer(self._system, sign * (xi[crossing] - to_support))[:, :, 0]
            rows[:, crossing] = np.einsum("fxk,fkj->fxj", rest, first)
        return rows

    def end_stiffness(self, offset_m):
        """Dynamic stiffness (n_f, 2, 2) of the semi-infinite continuation of this rail to +x, cut
        ``offset_m`` in [0, d) past its last support (which is not part of it): the exact end of a
        finite model whose support grid it continues."""
        offset = float(checks.non_negative("offset_m", offset_m))
        if offset >= self.spacing_m:
            raise InputError(f"offset_m: must be < the spacing {self.spacing_m:g} m, got {offset:g}")
        right, _, _, _ = self._waves(offset / self.spacing_m)
        return _end_stiffness(right, self._system.bending, self.spacing_m)


# --------------------------------------------------------------------------------------------------
# Finite rail on discrete supports
# --------------------------------------------------------------------------------------------------

def finite_rail_receptance(beam, freq_hz, length_m, support_positions_m, support_stiffness, force_positions_m,
                           response_positions_m, ends=("free", "free")):
    """Receptances of a rail of length L on point supports, exact (spans split at every force, support and
    response position; no discretisation error).

    Parameters
    ----------
    beam : `TimoshenkoBeam`
    freq_hz : array_like (n_f,), Hz, > 0
    length_m : L, m; the rail is x in [0, L]
    support_positions_m : (n_s,) in [0, L], at least two
    support_stiffness : N/m per support: callable of ``freq_hz`` or array (n_f,), (n_f, 1), (n_f, n_s), or
        a scalar (see `support_stiffness`)
    force_positions_m, response_positions_m : (n_force,), (n_resp,) in [0, L], m
    ends : (left, right), each of `END_CONDITIONS`:

        - ``"free"``, ``"pinned"`` (w = 0), ``"clamped"`` (w = ψ = 0);
        - ``"periodic"``: the exact semi-infinite continuation of the support grid (spacing and support
          stiffness of the two outermost supports on that side): the finite model then is the infinite
          rail;
        - ``"continuous"``: a semi-infinite Timoshenko beam on the smeared support k/d (k and d of the
          outermost support and span): an approximately non-reflecting end.

    Returns
    -------
    numpy.ndarray, complex, shape (n_f, n_resp, n_force), m/N: w at each response position per unit
        vertical force at each force position.
    """
    freq = _frequencies(freq_hz, positive=True)
    omega = 2 * np.pi * freq
    length = float(checks.positive("length_m", length_m))
    supports = np.sort(_positions("support_positions_m", support_positions_m, length))
    forces = _positions("force_positions_m", force_positions_m, length)
    responses = _positions("response_positions_m", response_positions_m, length)
    if len(supports) < 2:
        raise InputError(f"support_positions_m: at least two supports are needed, got {len(supports)}")
    if not isinstance(ends, (tuple, list)) or len(ends) != 2:
        raise InputError(f"ends: must be a pair (left, right), got {ends!r}")
    for end in ends:
        checks.choice("ends", end, END_CONDITIONS)
    k_support = _stiffness_values("support_stiffness", support_stiffness, freq, len(supports))

    nodes = _merge(np.concatenate([[0.0, length], supports, forces, responses]), 1e-9 * length)
    index = lambda x: np.abs(nodes[None, :] - x[:, None]).argmin(axis=1)  # noqa: E731
    n_nodes, n_f = len(nodes), len(freq)
    diagonal = np.zeros((n_nodes, n_f, 2, 2), complex)
    coupling = np.empty((n_nodes - 1, n_f, 2, 2), complex)
    spans, element_of = np.unique(np.round(np.diff(nodes), 12), return_inverse=True)
    stiffness = [element_stiffness(beam, freq, span) for span in spans]
    for e, kind in enumerate(element_of):
        diagonal[e] += stiffness[kind][:, :2, :2]
        diagonal[e + 1] += stiffness[kind][:, 2:, 2:]
        coupling[e] = stiffness[kind][:, :2, 2:]
    np.add.at(diagonal[..., 0, 0], index(supports), k_support.T)

    constrained = []
    for side, end in enumerate(ends):
        node = 0 if side == 0 else n_nodes - 1
        if end in ("periodic", "continuous"):
            outer = (supports[0], supports[1]) if side == 0 else (supports[-1], supports[-2])
            spacing = abs(outer[1] - outer[0])
            stiffness_outer = k_support[:, 0 if side == 0 else -1]
            cut = outer[0] if side == 0 else length - outer[0]  # from the outermost support to the end
            if end == "periodic":
                if cut >= spacing:
                    raise InputError(f"ends: a periodic end must lie less than one spacing ({spacing:g} m) past "
                                     f"the outermost support, got {cut:g} m")
                end_stiffness = PeriodicRail(beam, freq, spacing, stiffness_outer).end_stiffness(cut)
            else:
                end_stiffness = _continuous_end_stiffness(beam, omega, stiffness_outer / spacing, spacing)
            diagonal[node] += _mirrored(end_stiffness) if side == 0 else end_stiffness
        else:
            constrained += [(node, dof) for dof in {"free": (), "pinned": (0,), "clamped": (0, 1)}[end]]

    load = np.zeros((n_nodes, n_f, 2, len(forces)), complex)
    for j, node in enumerate(index(forces)):
        load[node, :, 0, j] += 1.0
    for node, dof in constrained:  # w or ψ = 0: the row and column become the identity
        diagonal[node, :, dof, :] = diagonal[node, :, :, dof] = 0.0
        diagonal[node, :, dof, dof] = 1.0
        if node > 0:
            coupling[node - 1, :, :, dof] = 0.0
        if node < n_nodes - 1:
            coupling[node, :, dof, :] = 0.0
        load[node, :, dof] = 0.0
    displacement = _block_tridiagonal_solve(diagonal, coupling, load)
    return displacement[index(responses), :, 0, :].transpose(1, 0, 2)


def _block_tridiagonal_solve(diagonal, coupling, load):
    """Solve the symmetric block-tridiagonal system (blocks D_i, U_i, U_i^T), batched over frequency.

    diagonal (n, n_f, 2, 2), coupling (n − 1, n_f, 2, 2), load (n, n_f, 2, n_rhs) -> (n, n_f, 2, n_rhs).
    Block elimination from the left: the eliminated pivots are the dynamic stiffness of the rail left of
    each node, condensed to it (non-singular for a damped rail).
    """
    pivots, rhs = diagonal.copy(), load.copy()
    for i in range(1, len(pivots)):
        lower = coupling[i - 1].swapaxes(-1, -2)
        solved = np.linalg.solve(pivots[i - 1], np.concatenate([coupling[i - 1], rhs[i - 1]], axis=-1))
        pivots[i] -= lower @ solved[..., :2]
        rhs[i] -= lower @ solved[..., 2:]
    result = np.empty_like(rhs)
    result[-1] = np.linalg.solve(pivots[-1], rhs[-1])
    for i in range(len(pivots) - 2, -1, -1):
        result[i] = np.linalg.solve(pivots[i], rhs[i] - coupling[i] @ result[i + 1])
    return result


def _merge(positions, tolerance):
    """Sorted positions with points closer than ``tolerance`` merged."""
    x = np.sort(positions)
    return x[np.concatenate([[True], np.diff(x) > tolerance])]


def _positions(name, value, length):
    x = np.atleast_1d(checks.as_finite_array(name, value))
    if x.ndim != 1 or len(x) == 0:
        raise InputError(f"{name}: must be a non-empty 1-D list of positions, got shape {x.shape}")
    if np.any((x < 0) | (x > length)):
        raise InputError(f"{name}: must lie in [0, {length:g}] m (the rail), got {x.min():g} .. {x.max():g}")
    return x


# --------------------------------------------------------------------------------------------------
# Continuously supported infinite beam (closed forms)
# --------------------------------------------------------------------------------------------------

def continuous_receptance(beam, freq_hz, foundation_N_m2, distance_m, theory="timoshenko"):
    """Closed-form receptance of an infinite beam on a continuous foundation (Winkler), m/N.

    Timoshenko: with β = (ρAω² − k_f)/κGA and the dispersion roots s_j = μ_j² (Re μ_j > 0; lossless
    propagating waves μ = ik, k > 0, outgoing), the symmetric solution w = Σ a_j e^{−μ_j |x|} with
    ψ(0) = 0 and Q(0+) = −F/2 gives a_1 = μ1 (s2 + β)/(2κGA β (s1 − s2)) and
    a_2 = −μ2 (s1 + β)/(2κGA β (s1 − s2))
    (Grassie, Gregory, Harrison & Johnson, J. Mech. Eng. Sci. 24 (1982) 77; Thompson, Railway Noise and
    Vibration (2009) ch. 3). Removable singularity at ρAω² = k_f for a lossless foundation.
    Euler–Bernoulli (EI, ρA only): α(x) = −(i e^{−ik|x|} + e^{−k|x|})/(4 EI k³), k⁴ = (ρAω² − k_f)/EI,
    Re k > 0 >= Im k.

    Parameters
    ----------
    beam : `TimoshenkoBeam` (with loss factor η: EI, κGA complex)
    freq_hz : (n_f,), Hz, > 0
    foundation_N_m2 : k_f, N/m² (per metre of rail): callable, array (n_f,) or scalar; for a smeared
        discrete support k_f = k/d. 0 gives the free rail.
    distance_m : (n_x,) distances from the force, m
    theory : ``"timoshenko"`` or ``"euler-bernoulli"``

    Returns
    -------
    numpy.ndarray, complex, (n_f, n_x), m/N
    """
    freq = _frequencies(freq_hz, positive=True)
    omega = 2 * np.pi * freq
    foundation = _stiffness_values("foundation_N_m2", foundation_N_m2, freq, 1)[:, 0]
    x = np.abs(np.atleast_1d(checks.as_finite_array("distance_m", distance_m)))[None, :]
    checks.choice("theory", theory, ("timoshenko", "euler-bernoulli"))
    bending = beam.complex_bending_stiffness
    dynamic = beam.mass_per_length_kg_m * omega**2 - foundation
    if theory == "euler-bernoulli":
        k = (dynamic / bending + 0j) ** 0.25
        k = np.where(k.imag > 0, -1j * k, k)[:, None]  # the root with Re k > 0 >= Im k
        return -(1j * np.exp(-1j * k * x) + np.exp(-k * x)) / (4 * bending * k**3)
    amplitude, mu = continuous_waves(beam, freq, foundation)
    return np.sum(amplitude[:, None, :] * np.exp(-mu[:, None, :] * x[..., None]), axis=2)


def continuous_waves(beam, freq_hz, foundation_N_m2):
    """The two waves of the infinite Timoshenko beam on a foundation under a unit force at x = 0:
    w(x) = Σ_j a_j e^{−μ_j |x|} (see `continuous_receptance`).

    Returns
    -------
    amplitude : (n_f, 2) complex a_j, m/N
    mu : (n_f, 2) complex μ_j, 1/m, Re μ >= 0 (decay of the wave amplitude, Np/m: Re μ)
    """
    freq = _frequencies(freq_hz, positive=True)
    omega = 2 * np.pi * freq
    foundation = _stiffness_values("foundation_N_m2", foundation_N_m2, freq, 1)[:, 0]
    shear = beam.shear_stiffness_N * (1 + 1j * beam.loss_factor)
    bending = beam.complex_bending_stiffness
    dynamic = beam.mass_per_length_kg_m * omega**2 - foundation
    rotary = beam.rotary_inertia_kg_m * omega**2
    beta = dynamic / shear
    s = np.stack(_biquadratic_roots(rotary / bending + beta, dynamic * (rotary - shear) / (shear * bending)), -1)
    mu = np.sqrt(s)
    lossless = np.abs(mu.real) <= 1e-12 * np.abs(mu)
    mu = np.where(np.where(lossless, mu.imag < 0, mu.real < 0), -mu, mu)
    s1, s2 = s[:, 0], s[:, 1]
    denominator = 2 * shear * beta * (s1 - s2)
    amplitude = np.stack([mu[:, 0] * (s2 + beta), -mu[:, 1] * (s1 + beta)], axis=-1) / denominator[:, None]
    return amplitude, mu


# --------------------------------------------------------------------------------------------------
# Supports, wheel and contact
# --------------------------------------------------------------------------------------------------

def support_stiffness(freq_hz, pad, sleeper_mass_kg=None, ballast=None):
    """Dynamic stiffness of one rail support, N/m, shape (n_f,).

    Slab track (default): the pad on rigid ground, k = k_pad. With a sleeper (or slab share) of mass m on
    a ballast stiffness k_b below it: k = k_pad (k_b − ω² m)/(k_pad + k_b − ω² m).

    Parameters
    ----------
    freq_hz : (n_f,), Hz
    pad, ballast : N/m, complex: callable of ``freq_hz`` (e.g. ``FractionalZener.complex_stiffness``),
        array (n_f,) or (n_f, 1), or a scalar
    sleeper_mass_kg : kg per support (with ``ballast``)
    """
    freq = _frequencies(freq_hz)
    k_pad = _stiffness_values("pad", pad, freq, 1)[:, 0]
    if sleeper_mass_kg is None and ballast is None:
        return k_pad
    if sleeper_mass_kg is None or ballast is None:
        raise InputError("sleeper_mass_kg, ballast: give both (a sleeper on ballast) or neither (slab track)")
    below = _stiffness_values("ballast", ballast, freq, 1)[:, 0] - (2 * np.pi * freq) ** 2 * float(
        checks.positive("sleeper_mass_kg", sleeper_mass_kg))
    return k_pad * below / (k_pad + below)


def chain_receptance(freq_hz, masses_kg, stiffnesses):
    """Driving-point receptance (m/N, (n_f,)) at the first mass of a chain of rigid masses
    m_0 – k_1 – m_1 – k_2 – … – m_n with the top mass free: a wheel (m_0) with its primary suspension
    (k_1) and bogie share (m_1), secondary suspension (k_2) and car-body share (m_2).

    Parameters
    ----------
    freq_hz : (n_f,), Hz, > 0
    masses_kg : (n + 1,) kg, > 0
    stiffnesses : n springs, N/m, each a callable of ``freq_hz``, an array (n_f,) or a scalar (complex
        for damping: k + iωc, or a Zener law's complex stiffness)
    """
    freq = _frequencies(freq_hz, positive=True)
    masses = np.atleast_1d(checks.positive("masses_kg", masses_kg))
    if masses.ndim != 1 or len(stiffnesses) != len(masses) - 1:
        raise InputError(f"stiffnesses: need one spring between each pair of the {masses.size} masses, "
                         f"got {len(stiffnesses)}")
    omega2 = (2 * np.pi * freq) ** 2
    above = np.zeros(len(freq), complex)  # dynamic stiffness of what sits on the current mass
    for mass, spring in zip(masses[:0:-1], stiffnesses[::-1]):
        k = _stiffness_values("stiffnesses", spring, freq, 1)[:, 0]
        body = above - omega2 * mass
        above = k * body / (k + body)
    return 1.0 / (above - omega2 * masses[0])


def contact_force_per_irregularity(rail_receptance, wheel_receptance, contact_stiffness_N_m):
    """Wheel–rail force per unit irregularity, P/r = −1/(α_w + α_c + α_r), N/m, (n_f,).

    Linear contact of one wheel with the rail: P the contact force (compression positive), r the
    irregularity with the sign of `cvts_mbs.elements.contact` (the Hertz spring compresses by the
    wheel–rail approach minus r), α_w and α_r the driving-point receptances (displacement along the force
    applied at the same point, m/N) of the wheel and of the rail at the contact, α_c = 1/k_H with k_H
    the linearised Hertz stiffness (`HertzContact.linear_stiffness` at the static wheel load).
    """
    alpha_w = np.asarray(wheel_receptance, complex)
    alpha_r = np.asarray(rail_receptance, complex)
    k_h = checks.positive("contact_stiffness_N_m", contact_stiffness_N_m)
    return -1.0 / (alpha_w + 1.0 / k_h + alpha_r)


# --------------------------------------------------------------------------------------------------
# Input helpers
# --------------------------------------------------------------------------------------------------

def _frequencies(freq_hz, positive=False):
    freq = np.atleast_1d(checks.as_finite_array("freq_hz", freq_hz))
    if freq.ndim != 1:
        raise InputError(f"freq_hz: must be a scalar or 1-D, got shape {freq.shape}")
    if np.any(freq <= 0) if positive else np.any(freq < 0):
        raise InputError(f"freq_hz: must be {'> 0' if positive else '>= 0'}, got min {freq.min():g}")
    return freq


def _stiffness_values(name, value, freq, count):
    """A stiffness given as callable / array / scalar, evaluated and broadcast to (n_f, count), complex."""
    values = value(freq) if callable(value) else value
    try:
        values = np.asarray(values, dtype=complex)
    except (TypeError, ValueError):
        raise InputError(f"{name}: must be a number, an array or a callable of freq_hz, got {value!r}") from None
    n = len(freq)
    if values.ndim == 1 and values.shape[0] == n:
        values = values[:, None]
    if values.shape not in ((), (n, 1), (n, count)):
        raise InputError(f"{name}: must be a scalar or have shape ({n},), ({n}, 1) or ({n}, {count}), "
                         f"got {values.shape}")
    if not np.all(np.isfinite(values)):
        raise InputError(f"{name}: must be finite")
    return np.broadcast_to(values, (n, count))
