"""A decoded dpctl log: `LogData`, a `Trajectory` read back from a file.

A log reads back as the same result type a simulation returns, so everything that takes a
`Trajectory` takes a log too. Its `events` are the /dpctl/mode and /dpctl/flip records merged
into kernel event rows (`merged_events`); its `metrics` are the ones stored at run time and
`metrics_vector` is None. The records stay as read: `modes` (columns `MODE_FIELDS`) and
`flips` (`FLIP_FIELDS`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dpctl.core import layout as L
from dpctl.log.foxglove import FOXGLOVE_TOPICS
from dpctl.log.schemas import FLIP_FIELDS, MODE_FIELDS
from dpctl.scenario.models import Scenario
from dpctl.trajectory import Metrics, Trajectory

__all__ = ["LogData", "merged_events"]


def merged_events(modes: np.ndarray, flips: np.ndarray, sampled: bool) -> np.ndarray:
    """The mode and flip records as kernel event rows (`layout.EVENT_FIELDS`), in time order
    (a mode switch before a flip at the same instant, as the kernel records them); a located
    record is ``TIMING_LOCATED``, an unlocated one ``TIMING_SAMPLE`` under sampled control and
    ``TIMING_STEP_END`` otherwise.

    Parameters
    ----------
    modes, flips : numpy.ndarray
        A log's /dpctl/mode rows (columns `MODE_FIELDS`) and /dpctl/flip rows (`FLIP_FIELDS`).
    sampled : bool
        The run used sampled control (an unlocated jump happened at a control sample).

    Returns
    -------
    numpy.ndarray, shape (len(modes) + len(flips), layout.N_EVENT)
        NaN where a record lacks the field (a flip's region, psi, pos_err).
    """
    unlocated = L.TIMING_SAMPLE if sampled else L.TIMING_STEP_END
    parts = []
    for rows, names, kind in ((modes, MODE_FIELDS, L.KIND_MODE), (flips, FLIP_FIELDS, None)):
        ev = np.full((len(rows), L.N_EVENT), np.nan)
        for j, name in enumerate(names):
            col = L.E_KIND if name == "which" else L.EVENT_FIELDS.index(name)
            ev[:, col] = rows[:, j]
        if kind is not None:
            ev[:, L.E_KIND] = kind
        ev[:, L.E_LOCATED] = np.where(ev[:, L.E_LOCATED] > 0.5, L.TIMING_LOCATED, unlocated)
        parts.append(ev)
    events = np.concatenate(parts)
    return events[np.argsort(events[:, L.E_T], kind="stable")]


@dataclass(repr=False)
class LogData(Trajectory):
    """A dpctl log, decoded: a `Trajectory` (samples, events, metrics; see the module
    docstring) plus what the file holds (its records, metadata, stored metrics and verdict)."""

    path: Path
    scenario: Scenario
    scenario_text: str
    samples: np.ndarray
    modes: np.ndarray
    flips: np.ndarray
    info: dict[str, str]
    stored_metrics: dict[str, Any]
    stored_verdict: dict[str, Any]
    topics: dict[str, int] = field(default_factory=dict)
    schemas: dict[str, str] = field(default_factory=dict)
    profile: str = ""
    library: str = ""

    def __post_init__(self) -> None:
        sampled = getattr(self.scenario.controller, "sample_rate_hz", None) is not None
        self.events = merged_events(self.modes, self.flips, sampled)
        self.metrics_vector = None
        self.metrics = Metrics(self.stored_metrics)

    @property
    def dt_s(self) -> float:
        return float(self.info.get("dt_s", self.scenario.simulation.dt_s))

    @property
    def log_every_steps(self) -> int:
        """Integration steps between two logged samples (1: every grid point is in the log)."""
        try:
            return max(1, int(self.info.get("log_every_steps", "0")))
        except ValueError:
            return 0

    @property
    def full_rate(self) -> bool:
        """True when every integration grid point was logged (`log_rate_hz` = 1 / dt_s)."""
        return self.log_every_steps == 1

    @property
    def log_rate_hz(self) -> float:
        return 1.0 / (self.log_every_steps * self.dt_s)

    @property
    def has_foxglove_topics(self) -> bool:
        return all(t in self.topics for t in FOXGLOVE_TOPICS)
