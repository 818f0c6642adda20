"""Rail section and material data read from ``models/rails/<name>.toml``."""

import dataclasses



@dataclasses.dataclass(frozen=True)
class RailSection:
    """Material and nominal section of a rail (SI units)."""

    name: str
    youngs_modulus_Pa: float
    shear_modulus_Pa: float
    density_kg_m3: float
    mass_per_length_kg_m: float
    area_m2: float
    second_moment_vertical_m4: float
    second_moment_lateral_m4: float
    height_m: float
    foot_width_m: float
    head_width_m: float
    shear_coefficient_vertical: float
    shear_coefficient_lateral: float
    source_file: str
    crown_radius_m: float | None = None     # the head's crown radius (the Hertz patch; not the modal bases)

    @classmethod
    def from_spec(cls, spec):
        """From a rail file's spec (`cvts_mbs.spec.RailFile`)."""
        return cls(name=spec.name, **spec.material.model_dump(), **spec.section.model_dump(),
                   source_file=str(spec.source_file or spec.file))

    @property
    def poisson_ratio(self):
        """nu = E / (2 G) - 1."""
        return self.youngs_modulus_Pa / (2 * self.shear_modulus_Pa) - 1


def load_rail(name_or_path="chn60"):
    """A rail file (a name in ``models/rails``, a path, or its table as a dict) as a `RailSection`."""
    from ..spec import read_rail

    return RailSection.from_spec(read_rail(name_or_path))
