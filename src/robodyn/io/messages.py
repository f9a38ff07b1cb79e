"""Messages about untrusted input: how much of a file's text may be shown, and how.

Every refusal robodyn writes is one line ``"<source>: <problem>; fix: <what to do>"``;
text from the file itself is shown only through :func:`quote` (escaped, at most
:data:`SHOWN_CHARS` characters), so a hostile file cannot fill a terminal, forge a second
line or have its secrets echoed.
"""

from __future__ import annotations

__all__ = ["SHOWN_CHARS", "clean_source", "fail", "quote"]

#: The most characters of a file's own text shown in a message.
SHOWN_CHARS: int = 40


def quote(value: object, limit: int = SHOWN_CHARS) -> str:
    """`value` for a one-line message: ``repr``-escaped, at most `limit` characters of it.

    Control, format and line-separator characters are escaped by ``repr``; a cut is
    marked with ``…`` inside the quotes. Use it for anything that came from a file.
    """
    if not isinstance(value, (str, bytes)):
        try:
            value = str(value)
        except ValueError:  # an int too long for str(): never shown
            return f"<a {type(value).__name__} too long to show>"
    cut = len(value) > limit
    text = repr(value[:limit])
    return text[:-1] + "…" + text[-1] if cut else text


def clean_source(source: object) -> str:
    """A source name (path) made safe for one line: escaped only if it has odd characters."""
    text = str(source)
    return text if text.isprintable() else repr(text)[1:-1]


def fail(error: type[Exception], source: str, problem: str, fix: str) -> Exception:
    return error(f"{clean_source(source)}: {problem}; fix: {fix}")


# ------------------------------------------------------------------------------ parsing


