"""The session's view of its job's state: read-only properties over
:class:`~ndi_studio.job.steps.Job` (a mixin of the window's session; reads ``job``)."""

from __future__ import annotations

from typing import Any

from ..job import steps
from ..types import Plan


class JobState:
    """Read-only views of the job's results (a mixin of the session)."""

    @property
    def scan(self):
        """The imported scan (:class:`~ndi_studio.scan.importer.Scan`) or None."""
        return self.job.scan

    @property
    def part(self):
        """The part mesh and its reports (:class:`~ndi_studio.job.chain.PipelineResult`) or None."""
        return self.job.part

    @property
    def segments(self) -> list:
        return self.job.segments

    @property
    def segment_report(self):
        return self.job.segment_report

    @property
    def segment_params(self):
        return self.job.segment_params

    @property
    def planned_plan(self) -> Plan | None:
        """The plan as the planners made it (well-posed segments and fallback)."""
        return steps.with_fallback(self.job.planned, self.job.fallback)

    @property
    def plan(self) -> Plan | None:
        """The plan to judge and export: as planned, or refined."""
        return self.job.plan

    @property
    def refine_report(self) -> dict | None:
        return self.job.refine_report

    @property
    def coverage(self):
        return self.job.coverage

    @property
    def figures(self) -> dict[str, Any] | None:
        return self.job.figures

