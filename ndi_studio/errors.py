"""The one exception type for user errors.

Anything a user can cause (a bad file, a wrong option, an unreachable target) raises
:class:`NdiError` with a message that says what was wrong and what to do. The CLI
prints the message without a traceback and exits with status 2; library callers
(the GUI, the batch runner) catch it and carry on with the next item.
"""

from __future__ import annotations

#: the longest message or hint an error carries (characters); the rest is cut, saying so
MAX_MESSAGE = 4000
#: the longest value an error quotes (characters)
MAX_QUOTED = 80


def clipped(text: str, limit: int = MAX_MESSAGE) -> str:
    """``text`` cut to ``limit`` characters, saying how many were left out."""
    text = str(text)
    if len(text) <= limit:
        return text
    return f"{text[:limit]} … ({len(text) - limit:,} more characters)"


def quoted(value, limit: int = MAX_QUOTED) -> str:
    """``repr(value)`` for a message, cut to ``limit`` characters (a 10 MB string in a
    file is named by its start and its length, never echoed whole)."""
    if isinstance(value, (str, bytes)) and len(value) > limit:
        return f"{value[:limit]!r}… ({len(value):,} characters)"
    text = repr(value)
    return text if len(text) <= limit else f"{text[:limit]}… ({len(text):,} characters)"


class NdiError(Exception):
    """A user error: bad input, bad configuration, or an unsafe result.

    ``hint`` is the "what to do" half of the message; it is appended to ``str(err)``.
    Both are cut to :data:`MAX_MESSAGE` characters.
    """

    def __init__(self, message: str, hint: str | None = None):
        self.message = clipped(message)
        self.hint = clipped(hint) if hint is not None else None
        super().__init__(self.message if not self.hint else f"{self.message}\n  hint: {self.hint}")
