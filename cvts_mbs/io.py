"""Result files: atomic writing, JSON summaries, and HDF5 helpers (readable from MATLAB)."""

import contextlib
import json
import os
import tempfile
from pathlib import Path

import numpy as np

from .errors import InputError


def _creatable(flag, path, folder):
    """Raise `InputError` unless ``folder`` (the place where ``path`` is written) exists as a writable folder
    or can be created: its nearest existing ancestor is a writable folder."""
    existing = Path(folder).absolute()
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise InputError(f"{flag}: cannot create {path}: {existing} is a file, not a folder")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise InputError(f"{flag}: cannot create {path}: the folder {existing} is not writable")


def check_outputs(files=(), folders=()):
    """Check, before any long work, that every output a command will write can be written.

    Parameters
    ----------
    files : iterable of (flag, path): a file is written at ``path`` (None: not asked for). It must not be a
        folder, its folder must exist or be creatable (writable), and no two outputs may be the same file.
    folders : iterable of (flag, path) or (flag, path, names): a folder that is created if needed and gets
        files (``names``: those the command writes there, each of which must not be a folder).

    Raises `InputError` naming the flag and the rule; creates nothing.
    """
    seen = {}

    def claim(flag, path):
        key = os.path.normcase(os.path.abspath(path))
        if key in seen:
            raise InputError(f"{flag}: {path} is also the output of {seen[key]}; give another path")
        seen[key] = flag

    for flag, path in files:
        if path is None:
            continue
        if str(path).endswith(tuple(filter(None, (os.sep, os.altsep)))) or Path(path).is_dir():
            raise InputError(f"{flag}: {path} is a folder; give a file path")
        path = Path(path)
        _creatable(flag, path, path.parent)
        claim(flag, path)
    for flag, path, *names in folders:
        if path is None:
            continue
        path = Path(path)
        if path.exists() and not path.is_dir():
            raise InputError(f"{flag}: {path} is a file; give a folder")
        _creatable(flag, path, path)
        for name in (names[0] if names else ()):
            if (path / name).is_dir():
                raise InputError(f"{flag}: {path / name} is a folder; the command writes the file {name} there")
            claim(flag, path / name)


@contextlib.contextmanager
def atomic_path(path):
    """Yield a temporary path beside ``path``; move it onto ``path`` only if the block succeeds.

    An interrupted or failing writer therefore never leaves a truncated file at ``path``.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent)
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)   # mkstemp creates 0600; results are for others to read too
    try:
        yield Path(tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def _to_json(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def write_json(path, data):
    """Write ``data`` (numpy arrays allowed) as indented JSON, atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(data, indent=2, default=_to_json) + "\n")


def markdown_sections(text):
    """A Markdown text split at its ``## `` headings: [(heading or "" for the part before the first, body)]."""
    parts = ("\n" + text).split("\n## ")
    sections = [("", parts[0].lstrip("\n"))]
    for part in parts[1:]:
        heading, _, body = part.partition("\n")
        sections.append(("## " + heading, body))
    return sections


def write_report_sections(path, text):
    """Write the Markdown ``text`` into the report at ``path``, atomically: each of its ``## `` sections replaces
    the file's section of the same heading, the file's other sections stay in place, new ones go to the end;
    the text before the first heading is ``text``'s (the file's if ``text`` has none). Several scripts can so
    each own sections of one report."""
    path = Path(path)
    head, *sections = markdown_sections(text)
    new = dict(sections)
    old_head, *old = markdown_sections(path.read_text()) if path.is_file() else [("", "")]
    merged = [(heading, new.pop(heading, body)) for heading, body in old] + list(new.items())
    parts = [(head[1] or old_head[1]).rstrip("\n")] + [f"{heading}\n{body.rstrip()}" for heading, body in merged]
    with atomic_path(path) as tmp:
        tmp.write_text("\n\n".join(part for part in parts if part) + "\n")
