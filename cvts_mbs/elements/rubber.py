"""Rubber elements (railpads, primary suspensions): FD Zener (Eq. 1) in parallel with Berg friction (Eq. 2).

One piece for both solvers: the time stepper sums the two laws; the frequency domain uses the Zener
complex stiffness plus the friction's equivalent linearisation (Eq. 27-28, 31-32).
"""

import dataclasses

import numpy as np

from ..errors import InputError
from .fractional import FractionalZener
from .friction import BergFriction


@dataclasses.dataclass(frozen=True)
class RubberElement:
    """FD Zener element with optional Berg friction in parallel, vectorised over elements."""

    zener: FractionalZener
    friction: BergFriction | None = None

    @classmethod
    def from_spec(cls, spec):
        """From an element file's spec (`cvts_mbs.spec.ElementFile`): FD Zener + optional Berg friction."""
        z, berg = spec.fractional_zener, spec.berg_friction
        zener = FractionalZener(a=z.a_s_alpha, b=z.b_N_m, c=z.c_N_s_alpha_m, alpha=z.alpha)
        return cls(zener, None if berg is None else BergFriction(berg.f_max_N, berg.x2_m))

    def scaled(self, factor):
        """The same element with every force divided among ``1/factor`` parts: stiffness-like
        parameters (b, c, F_max) times ``factor`` (surface support, Eq. 31-32: factor = 1/N_face)."""
        z = self.zener
        zener = FractionalZener(z.a, z.b * factor, z.c * factor, z.alpha)
        friction = None if self.friction is None else BergFriction(self.friction.f_max * factor, self.friction.x2)
        return RubberElement(zener, friction)

    def complex_stiffness(self, freq_hz, amplitude=None, dt=None, scheme="gl"):
        """K*(omega), N/m, shape freq_hz.shape + (n_elements,): Zener (Eq. 27, 31) plus, with friction,
        its equivalent linearisation k_eq + i omega c_eq at the displacement ``amplitude`` (m)
        (Eq. 28, 32). With ``dt`` (s) the Zener part is that of the time stepper with this step and
        ``scheme`` ("gl" or "bdf2")."""
        stiffness = self.zener.complex_stiffness(freq_hz, dt=dt, scheme=scheme)
        if self.friction is None:
            return stiffness
        if amplitude is None:
            raise InputError("amplitude: required to linearise the friction")
        freq = np.asarray(freq_hz, dtype=float)[..., None]
        k_eq, c_eq = self.friction.equivalent_linearization(amplitude, freq)
        return stiffness + k_eq + 2j * np.pi * freq * c_eq

    def stepper(self, dt, memory="fast", x0=None, n_elements=None, **options):
        """Time stepper of the sum (trial ``force``/``tangent``, ``commit`` once per accepted step)."""
        return RubberStepper(self, dt, memory, x0, n_elements, options)


class RubberStepper:
    """Sum of a Zener stepper and (optionally) a Berg stepper sharing the displacement."""

    def __init__(self, element, dt, memory, x0, n_elements, options):
        self.zener = element.zener.stepper(dt, memory=memory, x0=x0, n_elements=n_elements, **options)
        self.parts = [self.zener]
        if element.friction is not None:
            self.parts.append(element.friction.stepper(x0=x0, n_elements=n_elements))

    def force(self, x, fraction=1.0):
        """Trial force at t_{n−1} + fraction h (`ZenerStepper.force`; the Berg law is rate-independent)."""
        return self.zener.force(x, fraction) + sum(part.force(x) for part in self.parts[1:])

    def tangent(self, x):
        return sum(part.tangent(x) for part in self.parts)

    def commit(self, x):
        return sum(part.commit(x) for part in self.parts)


def load_rubber_element(name_or_path):
    """An element file from ``models/elements`` (or a path): the element and its `ElementFile` spec."""
    from ..spec import read_element

    spec = read_element(name_or_path)
    return RubberElement.from_spec(spec), spec
