"""The one exception type for user errors.

Anything a user can cause (a bad file, a wrong option, an unreachable target) raises
:class:`NdiError` with a message that says what was wrong and what to do. The CLI
prints the message without a traceback and exits with status 2; library callers
(the GUI, the batch runner) catch it and carry on with the next item.
"""

from __future__ import annotations

import re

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


#: a quoted value in a message ('…' or "…", as repr writes it), longer than MAX_QUOTED and
#: with no space in it: a value, never prose between an apostrophe and a later quote
_LONG_QUOTED = re.compile("'([^'\\s]{%d,})'|\"([^\"\\s]{%d,})\"" % (MAX_QUOTED + 1, MAX_QUOTED + 1))


def shorten_quoted(text: str) -> str:
    """``text`` with every quoted value longer than :data:`MAX_QUOTED` (and with no
    space in it) named by its start and its length (a 10 MB string read from a file
    and quoted by ``!r`` comes out as ``'planned…' (10,485,760 characters)``)."""
    text = str(text)
    if len(text) <= MAX_QUOTED:
        return text
    return _LONG_QUOTED.sub(lambda m: quoted(m.group(1) if m.group(1) is not None else m.group(2)), text)


class NdiError(Exception):
    """A user error: bad input, bad configuration, or an unsafe result.

    ``hint`` is the "what to do" half of the message; it is appended to ``str(err)``.
    Every long value quoted in them is cut to its start and its length
    (:func:`shorten_quoted`), and both are cut to :data:`MAX_MESSAGE` characters.
    """

    def __init__(self, message: str, hint: str | None = None):
        self.message = clipped(shorten_quoted(message))
        self.hint = clipped(shorten_quoted(hint)) if hint is not None else None
        super().__init__(self.message if not self.hint else f"{self.message}\n  hint: {self.hint}")
