"""Names and messages from a scenario file, made safe to show on a terminal or in Markdown.

A name is data: whatever it holds (escape sequences, line breaks, HTML, table pipes), it
must not move the cursor, start a line, open a tag or a table cell where it is shown.
"""

from __future__ import annotations

import re

_MARKDOWN_INLINE = re.compile(r"([\\`*_\[\]|~])")  # what means something within a line
_HTML = str.maketrans({"&": "&amp;", "<": "&lt;", ">": "&gt;"})


def terminal_safe(text: object) -> str:
    """`text` with every non-printable character escaped as in a Python literal (\\x1b,
    \\r, \\u202e): a name or message from a file cannot move the cursor, ring the bell,
    rewrite the line or reverse its direction on the terminal."""
    return "".join(ch if ch.isprintable() else ch.encode("unicode_escape").decode("ascii")
                   for ch in str(text))


def markdown_text(text: object) -> str:
    """`text` as literal Markdown within a line (after other text, so nothing in it starts a
    line): `terminal_safe`, so a line break stays a visible ``\\n`` on the same line; the
    punctuation that means something within a line backslash-escaped (no emphasis, code,
    link or table cell); ``& < >`` as HTML entities (no tag)."""
    return _MARKDOWN_INLINE.sub(r"\\\1", terminal_safe(text)).translate(_HTML)


def counted(count: int, noun: str, plural: str | None = None) -> str:
    """`count` and the noun in the number it takes: "1 step", "2 steps", "0 UAVs"."""
    return f"{count} {noun if count == 1 else plural or noun + 's'}"
