"""Log lines a person reads: one format, and no line over :data:`MAX_LINE` characters."""

from __future__ import annotations

import logging

from .errors import clipped

#: the longest log line (characters); a longer message is cut, saying how much was left out
MAX_LINE = 1000
FORMAT = "%(levelname)s %(name)s: %(message)s"


class ShortFormatter(logging.Formatter):
    """:data:`FORMAT`, each line of a message cut to :data:`MAX_LINE` characters
    (a traceback, when one is logged, is kept whole)."""

    def __init__(self, fmt: str = FORMAT, max_line: int = MAX_LINE):
        super().__init__(fmt)
        self.max_line = max_line

    def formatMessage(self, record: logging.LogRecord) -> str:   # noqa: N802 - logging's name
        text = super().formatMessage(record)
        return "\n".join(clipped(line, self.max_line) for line in text.split("\n"))


def configure(level: int) -> None:
    """The root logger to stderr with :class:`ShortFormatter` (what ``basicConfig`` does)."""
    handler = logging.StreamHandler()
    handler.setFormatter(ShortFormatter())
    logging.basicConfig(level=level, handlers=[handler])
