"""Output paths checked before the work, and files written whole or not at all.

A command that writes checks its output path first, so that a path that cannot be written
(an existing file where a directory is wanted, a directory where a file is wanted, a path
under a regular file, a directory the user may not write in) is one line and exit 2 before a
simulation or a fit has run, and nothing is created. What the system still refuses later (a
full disk) is an :class:`OSError` that the CLI reports as one line naming the path.
"""

from __future__ import annotations

import os
import secrets
import pathlib

from ratescale.errors import InputError


def _nearest_existing(path: pathlib.Path) -> pathlib.Path:
    for candidate in (path, *path.parents):
        if os.path.lexists(candidate):
            return candidate
    return pathlib.Path(".")


def _check_creatable(path: pathlib.Path, option: str) -> None:
    """``path`` does not exist: its nearest existing ancestor is a directory we may write in."""
    anchor = _nearest_existing(path.parent if path.parent != path else path)
    if not anchor.is_dir():
        raise InputError(f"{option} {str(path)!r} cannot be created: {str(anchor)!r} is a file, "
                         "not a directory")
    if not os.access(anchor, os.W_OK | os.X_OK):
        raise InputError(f"{option} {str(path)!r} cannot be created: no permission to write in "
                         f"{str(anchor)!r}")


def check_output_dir(path, option: str = "--out") -> pathlib.Path:
    """The directory ``path`` exists and is writable, or can be created; nothing is created."""
    path = pathlib.Path(path)
    if os.path.lexists(path):
        if not path.is_dir():
            raise InputError(f"{option} {str(path)!r} is a file, not a directory")
        if not os.access(path, os.W_OK | os.X_OK):
            raise InputError(f"{option} {str(path)!r}: no permission to write in it")
        return path
    _check_creatable(path, option)
    return path


def check_output_file(path, option: str = "--out", force: bool | None = None) -> pathlib.Path:
    """The file ``path`` can be written: not a directory, its directory writable or creatable.

    ``force=False`` refuses an existing file (the command has a ``--force`` to overwrite it);
    ``None``: the command overwrites its output file by design.
    """
    path = pathlib.Path(path)
    if path.name in ("", ".", "..") or os.path.isdir(path):
        raise InputError(f"{option} {str(path)!r} is a directory; give a file name")
    if os.path.lexists(path):
        if force is False:
            raise InputError(f"{option} {str(path)!r} exists; give --force to overwrite it")
        if not os.access(path, os.W_OK) or not os.access(path.parent, os.W_OK | os.X_OK):
            raise InputError(f"{option} {str(path)!r}: no permission to write it")
        return path
    _check_creatable(path, option)
    return path


def _fsync_dir(directory: pathlib.Path) -> None:
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def atomic_write_bytes(path: pathlib.Path, data: bytes, *, durable: bool = True) -> None:
    """Write ``data`` to ``path`` so that readers see the old file, or all of the new one.

    The temporary file lives in the same directory (``os.replace`` is atomic only within one
    file system). ``durable``: fsync the file before the rename and the directory after it, so
    that the new file also survives a power loss (a killed process needs neither: the page
    cache outlives it).
    """
    path = pathlib.Path(path)
    tmp = path.parent / f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp"
    try:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            if durable:
                os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    if durable:
        _fsync_dir(path.parent)


def write_text_atomic(path, text: str) -> pathlib.Path:
    """Write ``text`` (UTF-8) to ``path`` with :func:`atomic_write_bytes`, creating its
    directory: a reader sees the old file or the new one, never half of one; a failed write
    leaves nothing behind."""
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(path, text.encode("utf-8"), durable=False)
    return path
