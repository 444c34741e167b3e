"""Reading a scenario file: a bounded read of a regular file, then the reader. Nothing of the
model is imported until the file is read, so a path that cannot be read answers at once."""

from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import TYPE_CHECKING

from eospp.scenario.errors import ScenarioError

if TYPE_CHECKING:
    from eospp.scenario.model import Scenario

MAX_FILE_BYTES = 16 * 2**20  # a scenario file; the built-in ones are about 1 kB


def load_scenario(path: str | os.PathLike[str]) -> Scenario:
    """Read and validate a scenario TOML file; raises `ScenarioError` naming the problem.

    Only a regular file of at most MAX_FILE_BYTES is read (a device such as /dev/zero or a
    huge file is refused before it fills memory); a UTF-8 byte-order mark is accepted."""
    p = Path(path)
    try:
        # Non-blocking, so that opening a FIFO with no writer does not wait for one.
        fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        with open(fd, "rb") as fh:
            info = os.fstat(fh.fileno())
            if not stat.S_ISREG(info.st_mode):
                raise ScenarioError(f"{p}: not a regular file")
            data = b"" if info.st_size > MAX_FILE_BYTES else fh.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise ScenarioError(f"{p}: cannot read file ({exc.strerror or exc})") from None
    if info.st_size > MAX_FILE_BYTES or len(data) > MAX_FILE_BYTES:
        raise ScenarioError(f"{p}: larger than the {MAX_FILE_BYTES // 2**20} MB a scenario "
                            "file may have")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise ScenarioError(f"{p}: not a UTF-8 text file") from None
    from eospp.scenario.reader import parse_scenario  # the model: only for a file read

    return parse_scenario(text, default_name=p.stem, source=str(p))
