"""Writing files atomically: write to a temporary file, then rename.

A file that exists under its final name is therefore always complete, whatever interrupts
the program (Ctrl-C, SIGKILL, a full disk). A symbolic link under a file's name is replaced
by the file, and one under a folder's name is refused (`own_folder`): nothing is written
outside the output folder.
"""

from __future__ import annotations

import io
import json
import os
import tempfile
from pathlib import Path
from typing import Any


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write `data` to `path` so that `path` is either the old file or the whole new one."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:  # name the file asked for, not the temporary one
        raise OSError(exc.errno, exc.strerror, str(path)) from None
    try:
        with os.fdopen(fd, "wb") as fh:
            # mkstemp makes the file 0600; give it the mode open() would: 0666 minus the umask.
            if hasattr(os, "fchmod"):
                os.fchmod(fh.fileno(), 0o666 & ~_umask())
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        Path(tmp).unlink(missing_ok=True)
        if isinstance(exc, OSError) and exc.filename is None:  # a full disk: say which file
            raise OSError(exc.errno, exc.strerror, str(path)) from exc
        raise


class FolderRefused(ValueError):
    """A folder eospp would write into cannot be used: a symbolic link (its files would land
    outside the output folder the user chose) or not a folder."""


def own_folder(path: str | Path, create: bool = True) -> Path:
    """`path` as a real folder (created if missing, with `create`); a symbolic link there,
    even to a folder, or a file is refused with `FolderRefused` naming it, before anything
    is written. (A symbolic link in place of one of eospp's files is replaced by the file,
    never followed: `atomic_write_bytes` renames over it.)"""
    path = Path(path)
    if path.is_symlink():
        raise FolderRefused(f"{path} is a symbolic link; eospp writes nothing outside its "
                            "output folder (remove the link or choose another folder)")
    if path.exists() and not path.is_dir():
        raise FolderRefused(f"{path} exists and is not a folder")
    if create:
        path.mkdir(parents=True, exist_ok=True)
    return path


def check_writable(folder: str | Path) -> None:
    """Raise OSError (naming `folder`) unless a file can be created in `folder` now: a
    temporary one is made and removed, as every atomic write makes one."""
    try:
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=".eospp-probe.", suffix=".tmp")
    except OSError as exc:
        raise OSError(exc.errno, exc.strerror, str(folder)) from None
    os.close(fd)
    os.unlink(tmp)


def publish(tmp: str | Path, path: str | Path) -> None:
    """Move a finished temporary file into place under `path`, with the mode open() would
    give it (0666 minus the umask; mkstemp makes 0600)."""
    os.chmod(tmp, 0o666 & ~_umask())
    os.replace(tmp, path)


def _umask() -> int:
    """The process's umask (reading it means setting it: set it straight back)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_text(path: str | Path, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: str | Path, obj: Any) -> None:
    atomic_write_text(path, json.dumps(obj, indent=2, allow_nan=False) + "\n")


def save_figure(fig: Any, path: str | Path) -> None:
    """Save a matplotlib figure atomically; the format follows the file's suffix."""
    buf = io.BytesIO()
    fig.savefig(buf, format=Path(path).suffix.lstrip(".") or "png")
    atomic_write_bytes(path, buf.getvalue())
