"""What a step of the window's session reports: its result (:class:`StepResult`), the
session log's lines (:class:`LogEntry`) and the handler that collects the warnings the
pipeline logs during one step."""

from __future__ import annotations

import logging
from dataclasses import dataclass, field


@dataclass
class StepResult:
    """What one step did: ``ok``; a one-line ``summary``; the user-facing ``error``
    (the NdiError message) when it failed; ``notes`` (warnings the pipeline raised);
    wall-clock ``seconds``; ``cancelled``: the operator stopped it (the session was put
    back as it was before the step)."""

    step: str
    ok: bool
    summary: str = ""
    error: str | None = None
    notes: list[str] = field(default_factory=list)
    seconds: float = 0.0
    cancelled: bool = False


@dataclass(frozen=True)
class LogEntry:
    level: str     # "info" | "warning" | "error"
    step: str
    text: str

    def line(self) -> str:
        tag = {"info": "", "warning": "warning: ", "error": "ERROR: "}[self.level]
        return f"[{self.step}] {tag}{self.text}"


class StepCapture(logging.Handler):
    """Collects the pipeline's warnings (logging and warnings.warn) during one step."""

    def __init__(self):
        super().__init__(logging.WARNING)
        self.messages: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        msg = record.getMessage()
        if msg not in self.messages:
            self.messages.append(msg)
