"""Reading model files (TOML) with field-by-field validation.

Every field read through `field` is checked by a rule from `cvts_mbs.checks`; a missing file,
a missing field or a bad value raises `InputError` naming the file and the dotted field.
"""

import difflib
import tomllib
from pathlib import Path

from .errors import InputError


def _models_dir():
    """``cvts_mbs/models`` in an installed package (the wheel carries the repository's top-level ``models/``
    there, see ``setup.py``), else ``models/`` beside the package (a source tree or editable install)."""
    package = Path(__file__).resolve().parent
    for candidate in (package / "models", package.parent / "models"):
        if candidate.is_dir():
            return candidate
    return package.parent / "models"


#: The model-file library (vehicles, tracks, rails, elements, scenarios): the repository's top-level
#: ``models/``, shipped inside the package by a (non-editable) install.
MODELS_DIR = _models_dir()


def resolve_model_file(name_or_path, kind):
    """Path of a model file given a path or a bare name looked up in ``models/<kind>/<name>.toml``."""
    path = Path(name_or_path)
    candidates = [path] if path.suffix else [MODELS_DIR / kind / f"{name_or_path}.toml"]
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    known = sorted(p.stem for p in (MODELS_DIR / kind).glob("*.toml"))
    raise InputError(f"{kind} file: not found: {name_or_path!r} (known: {', '.join(known) or 'none'})")


def read_toml(path):
    """Parse a TOML file; a syntax error becomes a one-line `InputError` naming the file."""
    path = Path(path)
    try:
        with path.open("rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise InputError(f"model file: not found: {path}") from None
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not a TOML text file: invalid UTF-8 at byte {exc.start}") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: invalid TOML: {exc}") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read: {exc.strerror or exc}") from None


def check_keys(table, known, *, source="", table_name=""):
    """Raise `InputError` for the first key of ``table`` not in ``known``, naming ``table_name.key`` and the
    closest known key, e.g. ``refined.toml: options.rail_modle: unknown key (did you mean rail_model?)``.

    A ``table_name`` whose value is not a table is reported as such. Returns ``table``.
    """
    dotted = f"{table_name}." if table_name else ""
    if not isinstance(table, dict):
        raise InputError(f"{source}{table_name}: must be a table ([{table_name}]), got {table!r}")
    for key in table:
        if key not in known:
            close = difflib.get_close_matches(str(key), sorted(known), n=1)
            hint = f"did you mean {close[0]}?" if close else f"known: {', '.join(sorted(known))}"
            raise InputError(f"{source}{dotted}{key}: unknown key ({hint})")
    return table


def field(table, dotted, rule=None, *, source="", default=...):
    """Value at ``dotted`` ('material.youngs_modulus_Pa') checked with ``rule(name, value)``."""
    value = table
    for key in dotted.split("."):
        if not isinstance(value, dict) or key not in value:
            if default is not ...:
                return default
            raise InputError(f"{source}{dotted}: required field is missing")
        value = value[key]
    if rule is None:
        return value
    return rule(f"{source}{dotted}", value)
