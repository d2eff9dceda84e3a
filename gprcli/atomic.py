"""Atomic file writes: a failed run leaves no partial file and never replaces a good file with a bad one."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

from gprcli.errors import InputError


def check_output_path(path: str | os.PathLike) -> Path:
    """Raise unless ``path`` can be written as a file: not a directory, and no file where a folder must be.

    Missing parent folders are fine (:func:`atomic_path` creates them). Cheap, so the CLI calls it on every
    output option before any long work.

    Raises:
        InputError: ``path`` is a directory, or one of its parents is a file; the message names the path.
    """
    path = Path(path)
    if path.is_dir():
        raise InputError(f"{path}: is a directory, not a file")
    for parent in path.parents:
        if parent.exists():
            if not parent.is_dir():
                raise InputError(f"{path}: {parent} is not a directory")
            break
    return path


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it is renamed onto ``path``, on error removed.

    The temporary file keeps the target's suffix, so writers that pick a format by suffix still work.
    Missing parent folders are created.

    Raises:
        InputError: ``path`` cannot be written (see :func:`check_output_path`, or no permission); the
            message names the path.
    """
    path = check_output_path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(
            prefix=f".{path.stem}.", suffix=f"{path.suffix}.part{path.suffix}", dir=path.parent
        )
    except PermissionError:
        raise InputError(f"{path}: permission denied") from None
    os.close(fd)
    tmp = Path(tmp)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600 files; give the usual permissions
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_bytes(path: str | os.PathLike, data: bytes) -> None:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def write_text(path: str | os.PathLike, text: str) -> None:
    write_bytes(path, text.encode("utf-8"))
