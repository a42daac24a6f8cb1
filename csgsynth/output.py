"""Writing output files safely: never half a file, never over a file not meant to go.

Every output goes to a temporary file beside the target, is flushed and fsynced, and
is renamed over the target only when complete; an existing target is replaced only
when the caller passes ``force=True``.
"""

from __future__ import annotations

import os
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from .errors import InputError


def check_output_path(path: str | Path, force: bool = False) -> Path:
    """Validate an output path before any work is done; return it as a Path.

    Raises InputError if the directory does not exist, or if the file exists and
    ``force`` is false.
    """
    out = Path(path)
    parent = out.parent if str(out.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(f"output directory does not exist: {parent}")
    if out.is_dir():
        raise InputError(f"output path is a directory: {out}")
    if out.exists() and not force:
        raise InputError(f"output exists: {out} (pass --force to overwrite)")
    return out


@contextmanager
def atomic_output(path: str | Path, force: bool = False, binary: bool = False) -> Iterator[Path]:
    """Context manager yielding a temporary path to write; renamed to ``path`` on success.

    On any exception the temporary file is removed and ``path`` is left untouched.
    """
    out = check_output_path(path, force)
    fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", suffix=".tmp", dir=str(out.parent or "."))
    os.close(fd)
    os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; an output gets the usual mode
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        with open(tmp_path, "rb+") as handle:
            os.fsync(handle.fileno())
        if out.exists() and not force:  # appeared while we worked
            raise InputError(f"output exists: {out} (pass --force to overwrite)")
        os.replace(tmp_path, out)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


def _umask() -> int:
    current = os.umask(0)
    os.umask(current)
    return current


def write_text(path: str | Path, text: str, force: bool = False) -> Path:
    """Atomically write ``text`` to ``path``."""
    with atomic_output(path, force) as tmp:
        tmp.write_text(text)
    return Path(path)


def write_bytes(path: str | Path, data: bytes, force: bool = False) -> Path:
    """Atomically write ``data`` to ``path``."""
    with atomic_output(path, force) as tmp:
        tmp.write_bytes(data)
    return Path(path)


__all__ = ["check_output_path", "atomic_output", "write_text", "write_bytes"]
