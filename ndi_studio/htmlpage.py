"""The HTML reports (``report.html``, the batch's ``summary.html``) from the jinja2
templates in ``ndi_studio/templates/html``, rendered with autoescape: every value a
template prints is escaped, so a file name or a note can never become markup."""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any

import jinja2

from .errors import NdiError


def template_dir() -> Path:
    """``templates/html`` of the installed package (package data)."""
    d = Path(str(resources.files("ndi_studio").joinpath("templates", "html")))
    if not (d / "macros.j2").is_file():
        raise NdiError(f"HTML templates not found in {d}",
                       "reinstall NDI Studio: its package data (templates/html/*.j2) is missing")
    return d


def render(template: str, /, **context: Any) -> str:
    """The page of ``template`` with ``context`` (StrictUndefined: a missing value is
    a bug, not an empty cell)."""
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(str(template_dir())),
                             autoescape=True, undefined=jinja2.StrictUndefined,
                             trim_blocks=True, lstrip_blocks=True, keep_trailing_newline=True)
    return env.get_template(template).render(**context)
