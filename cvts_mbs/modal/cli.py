"""``cvts-mbs modes rail|wheelset``: compute (or load from the cache) a modal basis, write it and a summary.

The basis goes to ``--out`` (HDF5, `ModalBasis.save`; optional for the wheelset), a JSON summary to
``--json``: frequencies (Hz, ascending), mode classes, number of DOFs, section/material data, wall time,
cache status. A wheelset comes from ``--vehicle`` (a name or a path) or ``--model-file`` (a path).
"""

import sys
import time
from pathlib import Path

from ..config import MODELS_DIR, resolve_model_file
from ..errors import InputError
from ..io import check_outputs, write_json
from .beam import END_CONDITIONS, SUPPORTS, beam_rail_basis
from .cache import cache_file, cached_basis
from .rails import load_rail
from .wheelset import load_wheelset, wheelset_basis


#: The wheelset of ``modes wheelset`` without --vehicle or --model-file (Zhai's).
DEFAULT_WHEELSET = "wheelset_highspeed"


def _positions(text):
    """'0.3,0.9,1.5' -> [0.3, 0.9, 1.5] (railpad centres, m)."""
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise InputError(f"--pad-positions: must be comma-separated numbers (m), got {text!r}") from None


def _add_common(parser, out_required=True):
    request = parser.add_mutually_exclusive_group()
    request.add_argument("--n-modes", type=int, help="number of modes (lowest first)")
    request.add_argument("--f-max", type=float, metavar="HZ", help="all modes up to this frequency, Hz")
    parser.add_argument("--out", type=Path, required=out_required,
                        help="modal basis file to write (HDF5)" + ("" if out_required else "; optional"))
    parser.add_argument("--json", type=Path, required=True, metavar="SUMMARY", help="JSON summary to write")
    parser.add_argument("--cache-dir", type=Path, help="cache directory (default $CVTS_MBS_CACHE or ~/.cache/cvts-mbs)")
    parser.add_argument("--no-cache", action="store_true", help="always recompute, do not read or write the cache")


def register(subparsers):
    """Add the ``modes`` command with its ``rail`` and ``wheelset`` sub-commands."""
    modes = subparsers.add_parser("modes", help="modal bases of rails and wheelsets",
                                  description=__doc__.splitlines()[0])
    bodies = modes.add_subparsers(dest="body", required=True, metavar="BODY")

    rail = bodies.add_parser("rail", help="rail: 3D solid or Timoshenko beam, modes with given end conditions")
    rail.add_argument("--model", choices=("solid", "beam"), required=True)
    rail.add_argument("--profile", default="chn60", help="rail file name in models/rails or a path (default chn60)")
    rail.add_argument("--length", type=float, default=3.0, metavar="M", help="rail length, m (default 3)")
    rail.add_argument("--ends", choices=END_CONDITIONS, default="fixed", help="end conditions (default fixed)")
    rail.add_argument("--element-size", type=float, default=0.03, metavar="M",
                      help="element size along the rail, m (default 0.03)")
    rail.add_argument("--section-size", type=float, metavar="M", help="solid: element size in the cross-section, m")
    rail.add_argument("--half", action="store_true", help="solid: symmetric half model (vertical/symmetric modes)")
    rail.add_argument("--pad-positions", type=_positions, metavar="X1,X2,...", help="railpad centres, m")
    rail.add_argument("--support", choices=SUPPORTS, default="point", help="railpad support model (default point)")
    rail.add_argument("--pad-length", type=float, default=0.15, metavar="M", help="railpad length, m (default 0.15)")
    _add_common(rail)
    rail.set_defaults(func=run_rail)

    wheelset = bodies.add_parser("wheelset", help="wheelset: elastic (Timoshenko axle) or rigid")
    kind = wheelset.add_mutually_exclusive_group(required=True)
    kind.add_argument("--elastic", dest="elastic", action="store_true", help="free-free modes of the elastic wheelset")
    kind.add_argument("--rigid", dest="elastic", action="store_false", help="rigid-body modes only")
    source = wheelset.add_mutually_exclusive_group()
    source.add_argument("--vehicle",
                        help="wheelset file name in models/vehicles or a path (default wheelset_highspeed)")
    source.add_argument("--model-file", type=Path, metavar="PATH",
                        help="wheelset model file (.toml) to use instead of --vehicle")
    wheelset.add_argument("--element-size", type=float, default=0.02, metavar="M",
                          help="axle element size, m (default 0.02)")
    _add_common(wheelset, out_required=False)
    wheelset.set_defaults(func=run_wheelset)


def _solid_builder():
    """The solid rail builder, imported only when asked for (gmsh and scikit-fem load slowly)."""
    from .solid import solid_rail_basis

    return solid_rail_basis


def _build(args, builder, inputs, model_files):
    """Compute or load the basis and write it; return the basis and the common part of the summary."""
    check_outputs(files=[("--out", args.out), ("--json", args.json)])
    start = time.perf_counter()
    if args.no_cache:
        basis, hit = builder(**inputs), False
    else:
        path = cache_file(builder, inputs, args.cache_dir, depends_on=model_files)
        hit = path.is_file()
        basis = cached_basis(builder, inputs, args.cache_dir, depends_on=model_files)
    if not args.quiet:
        print(f"modal basis ({builder.__name__}): {basis.n_modes} modes {'from the cache' if hit else 'computed'} in "
              f"{time.perf_counter() - start:.1f} s", file=sys.stderr, flush=True)
    if args.out is not None:
        basis.save(args.out)
    summary = {"body": basis.metadata.get("body"), "model": basis.metadata.get("model"),
               "frequencies_hz": basis.frequencies_hz, "mode_classes": basis.mode_classes,
               "n_modes": basis.n_modes, "n_dof": basis.metadata.get("n_dof"),
               "n_free_dof": basis.metadata.get("n_free_dof"),
               "node_sets": {name: int(index.size) for name, index in basis.node_sets.items()},
               "inputs": inputs, "input_hash": basis.metadata.get("input_hash"), "cache_hit": hit,
               "out": None if args.out is None else str(args.out), "wall_time_s": time.perf_counter() - start}
    return basis, summary


def run_rail(args):
    """``cvts-mbs modes rail``."""
    inputs = {"profile": args.profile, "length_m": args.length, "ends": args.ends,
              "element_size_m": args.element_size, "n_modes": args.n_modes, "f_max_hz": args.f_max,
              "pad_positions_m": args.pad_positions, "support": args.support, "pad_length_m": args.pad_length}
    if args.model == "beam":
        if args.section_size is not None or args.half:
            raise InputError("--section-size / --half: apply to --model solid only")
        builder = beam_rail_basis
    else:
        builder = _solid_builder()
        inputs["half"] = args.half
        if args.section_size is not None:
            inputs["section_size_m"] = args.section_size
    section = load_rail(args.profile)
    # the solid model also reads the rail outlines (models/rails/profiles/*.csv)
    outlines = sorted((MODELS_DIR / "rails" / "profiles").glob("*.csv")) if args.model == "solid" else []
    basis, summary = _build(args, builder, inputs, [section.source_file, *outlines])
    if args.model == "beam":  # the values the beam used (rho = mass per length / area, kappa)
        summary["section"] = basis.metadata["section"]
    else:  # the rail file's nominal values, and the solid model's own (mesh section, scaled density)
        summary["section"] = {"A": section.area_m2, "Iy": section.second_moment_vertical_m4,
                              "Iz": section.second_moment_lateral_m4, "E": section.youngs_modulus_Pa,
                              "nu": section.poisson_ratio, "rho": section.density_kg_m3}
        summary["model_section"] = basis.metadata.get("section")
        summary["model_material"] = basis.metadata.get("material")
    write_json(args.json, summary)


def _wheelset_file(args):
    """The wheelset the request names: ``--model-file`` (a path that must exist) or ``--vehicle``."""
    path = args.model_file
    if path is None:
        return args.vehicle or DEFAULT_WHEELSET
    if not path.is_file():
        raise InputError(f"--model-file: not found: {path}")
    if path.suffix != ".toml":
        raise InputError(f"--model-file: must be a .toml file, got {path}")
    return str(path)


def run_wheelset(args):
    """``cvts-mbs modes wheelset``."""
    vehicle = _wheelset_file(args)
    inputs = {"vehicle": vehicle, "elastic": args.elastic, "element_size_m": args.element_size,
              "n_modes": args.n_modes, "f_max_hz": args.f_max}
    wheelset = load_wheelset(vehicle)
    basis, summary = _build(args, wheelset_basis, inputs, [resolve_model_file(vehicle, "vehicles")])
    poisson_ratio = wheelset.youngs_modulus_Pa / (2 * wheelset.shear_modulus_Pa) - 1
    summary["section"] = {"E": wheelset.youngs_modulus_Pa, "nu": poisson_ratio, "rho": wheelset.density_kg_m3,
                          "kappa": wheelset.shear_coefficient, "stations": wheelset.stations_m,
                          "diameters": wheelset.diameters_m}
    summary["totals"] = {"mass_kg": wheelset.total_mass_kg, "roll_inertia_kg_m2": wheelset.roll_inertia_kg_m2}
    write_json(args.json, summary)
