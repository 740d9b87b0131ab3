"""The one registry of jobs (:mod:`optcoord.jobs.contract`): the command line and the campaign
engine find every job here, by name.

Each job's module is imported on first use, so a command loads only the libraries of its own
job (``check completeness`` never imports a solver).
"""

from __future__ import annotations

import importlib
from collections.abc import Iterator, Mapping

from optcoord.jobs.contract import Job

__all__ = ["JOBS"]

_PLACES = {
    "check_completeness": "optcoord.jobs.check_completeness:CompletenessJob",
    "synth_gains": "optcoord.jobs.synth_gains:SynthGainsJob",
    "check_gains": "optcoord.jobs.check_gains:CheckGainsJob",
    "pi": "optcoord.jobs.pi_job:PIJob",
    "optimality": "optcoord.jobs.optimality:OptimalityJob",
    "record": "optcoord.jobs.record:RecordJob",
    "formation": "optcoord.jobs.formation:FormationJob",
    "coverage": "optcoord.jobs.coverage:CoverageJob",
}


class _Registry(Mapping[str, Job]):
    """Name -> job, each built on first use."""

    def __init__(self, places: Mapping[str, str]) -> None:
        self._places = dict(places)
        self._jobs: dict[str, Job] = {}

    def __getitem__(self, name: str) -> Job:
        if name not in self._jobs:
            module, _, cls = self._places[name].partition(":")
            self._jobs[name] = getattr(importlib.import_module(module), cls)()
        return self._jobs[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._places)

    def __len__(self) -> int:
        return len(self._places)


JOBS: Mapping[str, Job] = _Registry(_PLACES)
"""Every job, by the name a campaign method's ``job`` and the command line use."""
