"""On-disk cache of modal bases, keyed by the hash of everything that determines them.

A basis is stored as ``<cache_dir>/<sha256>.h5`` (`ModalBasis.save`, written atomically), the hash
taken over the builder's name, the package version, the basis format (`BASIS_FORMAT`: what a basis
stores), the builder's keyword arguments and the contents
of the model files it reads. The default directory is ``$CVTS_MBS_CACHE`` or ``~/.cache/cvts-mbs``.
"""

import hashlib
import os
from pathlib import Path

from .. import __version__
from ..errors import InputError
from .basis import BASIS_FORMAT, ModalBasis, input_hash

#: Environment variable that sets the cache directory.
CACHE_ENV = "CVTS_MBS_CACHE"


def default_cache_dir():
    """``$CVTS_MBS_CACHE`` if set, else ``~/.cache/cvts-mbs``."""
    return Path(os.environ.get(CACHE_ENV) or Path.home() / ".cache" / "cvts-mbs")


def cache_key(builder, inputs, depends_on=()):
    """SHA-256 over builder name, package version, ``inputs`` and the bytes of the ``depends_on`` files."""
    files = {}
    for path in depends_on:
        try:
            files[str(path)] = hashlib.sha256(Path(path).read_bytes()).hexdigest()
        except OSError as exc:
            raise InputError(f"model file: unreadable {path}: {exc.strerror}") from None
    return input_hash({"builder": f"{builder.__module__}.{builder.__qualname__}", "version": __version__,
                       "format": BASIS_FORMAT, "inputs": inputs, "files": files})


def cache_file(builder, inputs, cache_dir=None, depends_on=()):
    """Path of the cache entry for ``builder(**inputs)`` (it exists once the basis was built)."""
    return Path(cache_dir or default_cache_dir()) / f"{cache_key(builder, inputs, depends_on)}.h5"


def cached_basis(builder, inputs, cache_dir=None, depends_on=()):
    """Return ``builder(**inputs)``, loading it from the cache when the same request was made before.

    Parameters
    ----------
    builder : callable returning a `ModalBasis` (e.g. `beam_rail_basis`, `wheelset_basis`)
    inputs : dict of JSON-serialisable keyword arguments for ``builder``
    cache_dir : directory of the cache files, or None for `default_cache_dir`
    depends_on : paths of model files the builder reads; their contents enter the key

    Returns
    -------
    ModalBasis
    """
    path = cache_file(builder, inputs, cache_dir, depends_on)
    if path.is_file():
        try:
            return ModalBasis.load(path)
        except InputError:
            pass  # an unreadable cache entry is rebuilt and overwritten below
    basis = builder(**inputs)
    basis.save(path)
    return basis
