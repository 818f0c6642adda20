"""Finding and parsing model files (TOML): the model-file library and one-line errors for unreadable files.
Their contents are validated by `cvts_mbs.spec`."""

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
