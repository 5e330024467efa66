"""Named results of a simulation: `Trajectory` (samples, events, metrics) and `Metrics`.

The arrays stay what the kernel and the log writer use (`samples`, `events`,
`metrics_vector`); everything a user reads goes by name and carries units
(`dpctl.units`)::

    traj = dpctl.simulate(scenario)
    traj.t, traj["pos_err"]                    # numpy arrays, s and m
    traj.metrics["t_entry_s"], traj.metrics.units["t_entry_s"]
    traj.to_pandas()                           # one row per log instant, units in .attrs
    traj.to_pandas("events")                   # one row per jump, int modes, bool located
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from dpctl import metrics as MX
from dpctl import units as U
from dpctl.core import layout as L

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

    from dpctl.scenario.models import Scenario

__all__ = ["Metrics", "Trajectory", "flat_metrics", "metrics_frame"]

#: event kinds (column ``kind`` of the events table), by code
EVENT_KINDS = {L.KIND_MODE: "mode", L.KIND_FLIP_HEADING_SIGN: "heading_flip",
               L.KIND_FLIP_DIPOLE_SIGN: "dipole_flip"}
#: how an event's time was found (column ``timing``), by code of the kernel's `located` slot
TIMINGS = {L.TIMING_STEP_END: "step_end", L.TIMING_LOCATED: "located",
           L.TIMING_SAMPLE: "sample"}


#: the error of a table method without pandas: it names the extra that installs it
PANDAS_MISSING = ("this needs pandas, an optional dependency of dpctl: "
                  "pip install 'dpctl[pandas]'")


def _pandas() -> Any:
    try:
        import pandas
    except ImportError:  # pragma: no cover - pandas is in the test extra
        raise ImportError(PANDAS_MISSING) from None
    return pandas


class Metrics(dict[str, Any]):
    """The metrics of one run: a JSON-ready dict (as `dpctl run --json` writes it) that also
    knows each value's unit and meaning (the types: `dpctl.metrics`).

    Examples
    --------
    >>> m = traj.metrics                                     # doctest: +SKIP
    >>> m["eps_after_entry_m"], m.units["eps_after_entry_m"]  # doctest: +SKIP
    (0.0123, 'm')
    """

    @property
    def units(self) -> dict[str, str]:
        """Metric name -> unit ('' for counts, flags and labels; '1' for fractions)."""
        return {k: MX.BY_NAME[k].unit for k in self if k in MX.BY_NAME}

    @property
    def descriptions(self) -> dict[str, str]:
        """Metric name -> what it measures."""
        return {k: MX.BY_NAME[k].description for k in self if k in MX.BY_NAME}

    def flat(self) -> dict[str, Any]:
        """One scalar per key (`flat_metrics`): the columns of a sweep table's row."""
        return flat_metrics(self)

    def __repr__(self) -> str:
        def show(k: str, v: Any) -> str:
            u = MX.BY_NAME[k].unit if k in MX.BY_NAME else ""
            if not isinstance(v, float):
                return f"{k}={v!r}"
            return f"{k}={v:.4g}" + (f" {u}" if u and u != "1" else "")
        keys = ("t_entry_s", "eps_after_entry_m", "final_error_m", "switches", "status")
        shown = ", ".join(show(k, self[k]) for k in keys if k in self)
        return f"Metrics({shown}, ... {len(self)} metrics)"


def flat_metrics(metrics: Mapping[str, Any]) -> dict[str, Any]:
    """The metrics as flat scalar columns (`dpctl.metrics.Metric.flat`): ``transitions`` ->
    ``transitions_1_2`` ... (0 when absent), ``time_in_mode_s`` -> ``time_in_mode_s_1`` ...;
    units: `units.flat_metric_units`. A mapping the registry does not know is flattened by its
    own keys."""
    out: dict[str, Any] = {}
    for k, v in metrics.items():
        if k in MX.BY_NAME and not (v is None and MX.BY_NAME[k].kind.startswith("per_")):
            out.update(MX.BY_NAME[k].flat(v))
        elif isinstance(v, dict):
            out.update((f"{k}_{sub}", x) for sub, x in v.items())
        else:
            out[k] = v
    return out


def metrics_frame(rows: Sequence[Mapping[str, Any]],
                  names: list[str] | None = None) -> pd.DataFrame:
    """A DataFrame of flat metrics, one row per run (`names` as the ``name`` column), with
    typed columns (nullable floats for metrics that may be None) and units in ``attrs``."""
    pd = _pandas()
    flat = [flat_metrics(m) for m in rows]
    cols = list(U.flat_metric_units())
    data: dict[str, Any] = {}
    if names is not None:
        data["name"] = pd.Series(names, dtype="string")
    for c in cols:
        vals = [r.get(c) for r in flat]
        sample = next((v for v in vals if v is not None), None)
        dtype = {bool: "bool", int: "int64", str: "string"}.get(type(sample))
        data[c] = (pd.Series(vals, dtype=dtype) if dtype else
                   pd.Series([np.nan if v is None else v for v in vals], dtype="float64"))
    df = pd.DataFrame(data)
    df.attrs["units"] = {c: u for c, u in U.flat_metric_units().items() if c in df.columns}
    return df


class Trajectory:
    """A simulated run: logged samples, every discrete event, and the run's metrics.

    Parameters
    ----------
    scenario : Scenario
        What was simulated.
    samples : numpy.ndarray, shape (N, layout.N_LOG)
        One row per log instant, columns `names` (``dpctl.units.SAMPLES``).
    events : numpy.ndarray, shape (M, layout.N_EVENT)
        One row per jump (mode switch or gamma1 sgn flip), columns ``dpctl.units.EVENTS``.
    metrics_vector : numpy.ndarray, shape (layout.N_METRICS,), or None
        The kernel's metrics, as it returned them (None for a log read back,
        `dpctl.log.data.LogData`, which holds the named metrics only).
    metrics : dict
        The same, named (``dpctl.simulate.metrics_from_vector(metrics_vector)``); kept as
        `Metrics`, which knows their units.

    Examples
    --------
    >>> traj = dpctl.simulate(dpctl.load_scenario("scenarios/paper/fig7.yaml"))  # doctest: +SKIP
    >>> traj.t[-1], traj["pos_err"].max(), traj.metrics["t_entry_s"]            # doctest: +SKIP
    >>> traj.to_pandas().plot(x="t", y="pos_err")                               # doctest: +SKIP
    """

    #: names of the logged signals, the columns of `samples`
    names: tuple[str, ...] = L.LOG_FIELDS
    metrics_vector: np.ndarray | None

    def __init__(self, scenario: Scenario, samples: np.ndarray, events: np.ndarray,
                 metrics_vector: np.ndarray | None, metrics: dict[str, Any]):
        self.scenario = scenario
        self.samples = samples
        self.events = events
        self.metrics_vector = metrics_vector
        self.metrics = Metrics(metrics)

    # -- named access ------------------------------------------------------------------------

    @property
    def t(self) -> np.ndarray:
        """Log instants, s."""
        return self.samples[:, L.L_T]

    def __getitem__(self, name: str) -> np.ndarray:
        """One logged signal by name, e.g. ``traj["x"]`` (unit: ``traj.units[name]``)."""
        try:
            return self.samples[:, L.LOG_FIELDS.index(name)]
        except ValueError:
            raise KeyError(f"no signal {name!r}; choose from {', '.join(L.LOG_FIELDS)}"
                           ) from None

    def __contains__(self, name: object) -> bool:
        return name in L.LOG_FIELDS

    def __iter__(self) -> Iterator[str]:
        return iter(L.LOG_FIELDS)

    def keys(self) -> tuple[str, ...]:
        """The signal names (as for a mapping)."""
        return L.LOG_FIELDS

    #: one logged signal by name, the same as ``traj[name]``
    column = __getitem__

    @property
    def units(self) -> dict[str, str]:
        """Signal name -> unit."""
        return {k: u for k, (u, _) in U.SAMPLES.items()}

    @property
    def mode_switches(self) -> np.ndarray:
        """Rows of `events` that are mode switches."""
        return self.events[self.events[:, L.E_KIND] == L.KIND_MODE]

    @property
    def sign_flips(self) -> np.ndarray:
        """Rows of `events` that are flips of gamma1's sgn() factors."""
        return self.events[self.events[:, L.E_KIND] != L.KIND_MODE]

    def event_column(self, name: str, rows: np.ndarray | None = None) -> np.ndarray:
        """One column of event rows by name (`layout.EVENT_FIELDS`): of `rows` (e.g.
        ``traj.mode_switches``), by default of every event."""
        try:
            j = L.EVENT_FIELDS.index(name)
        except ValueError:
            raise KeyError(f"no event column {name!r}; choose from "
                           f"{', '.join(L.EVENT_FIELDS)}") from None
        return (self.events if rows is None else rows)[:, j]

    @property
    def diverged(self) -> bool:
        """True when the run stopped early (non-finite state or left the sanity radius)."""
        return bool(self.metrics["diverged"])

    # -- tables ------------------------------------------------------------------------------

    def to_pandas(self, table: str = "samples") -> pd.DataFrame:
        """The samples or the events as a pandas DataFrame, units in ``df.attrs["units"]``.

        Parameters
        ----------
        table : {"samples", "events"}
            ``"samples"``: one row per log instant, a float column per signal, ``sigma`` as
            int. ``"events"``: one row per jump, with ``kind`` (int) and ``kind_name``
            (``mode``, ``heading_flip``, ``dipole_flip``), ``from``/``to``/``region`` as ints,
            ``region_name`` (A, B, G1, G2; empty for flips), ``located`` as a bool (the time
            was located on the switching surface) and ``timing`` (``step_end``, ``located``,
            ``sample``).

        Returns
        -------
        pandas.DataFrame
            ``attrs["units"]`` maps every column to its unit, ``attrs["descriptions"]`` to
            its meaning, ``attrs["scenario"]`` is the scenario's name.
        """
        if table not in ("samples", "events"):
            raise ValueError(f"table must be 'samples' or 'events', not {table!r}")
        return self._samples_frame() if table == "samples" else self._events_frame()

    def _samples_frame(self) -> pd.DataFrame:
        pd = _pandas()
        df = pd.DataFrame(self.samples, columns=list(L.LOG_FIELDS))
        df["sigma"] = df["sigma"].round().astype("int64")
        df.attrs.update(units=self.units, descriptions={k: d for k, (_, d) in U.SAMPLES.items()},
                        scenario=self.scenario.name)
        return df

    def _events_frame(self) -> pd.DataFrame:
        pd = _pandas()
        ev = self.events
        kind = ev[:, L.E_KIND].round().astype(np.int64)
        is_mode = kind == L.KIND_MODE
        region = np.nan_to_num(ev[:, L.E_REGION], nan=-1.0).round().astype(np.int64)
        regions = [int(r) if m else None for r, m in zip(region, is_mode, strict=True)]
        timing = ev[:, L.E_LOCATED].round().astype(np.int64)
        df = pd.DataFrame({
            "t": ev[:, L.E_T],
            "kind": kind,
            "kind_name": pd.Categorical([EVENT_KINDS[int(k)] for k in kind],
                                        categories=list(EVENT_KINDS.values())),
            **{c: ev[:, L.EVENT_FIELDS.index(c)].round().astype(np.int64)
               for c in ("from", "to")},
            "region": pd.array(regions, dtype="Int64"),
            "region_name": pd.Categorical([None if r is None else L.REGION_NAMES[r]
                                           for r in regions], categories=list(L.REGION_NAMES)),
            **{c: ev[:, L.EVENT_FIELDS.index(c)] for c in ("x", "y", "psi", "pos_err")},
            "located": timing == L.TIMING_LOCATED,
            "timing": pd.Categorical([TIMINGS[int(v)] for v in timing],
                                     categories=list(TIMINGS.values())),
            **{c: ev[:, L.EVENT_FIELDS.index(c)]
               for c in ("tau_u", "tau_r", "tau_u_cmd", "tau_r_cmd")},
        })
        units = {c: U.EVENTS[c][0] if c in U.EVENTS else "" for c in df.columns}
        desc = {c: U.EVENTS[c][1] for c in df.columns if c in U.EVENTS}
        desc.update(kind_name="kind of jump", region_name="region at a mode switch",
                    located="the jump time was located on the switching surface",
                    timing="how the jump time was found: step_end, located or sample",
                    region="region code at a mode switch (null for flips)")
        df.attrs.update(units=units, descriptions=desc, scenario=self.scenario.name)
        return df

    def __repr__(self) -> str:
        m = self.metrics
        n = len(self.samples)
        span = f"t = {self.t[0]:g}..{self.t[-1]:g} s" if n else "no samples"
        entry = m.get("t_entry_s")
        eps = m.get("eps_after_entry_m")
        parts = [f"{n} samples ({span})", f"{len(self.events)} events",
                 f"{m.get('switches')} switches",
                 "never entered B(0, r0)" if entry is None else f"entry {entry:.3g} s",
                 *([] if eps is None else [f"eps {eps:.3g} m"]), f"status {m.get('status')}"]
        return f"<Trajectory {self.scenario.name!r}: {', '.join(parts)}>"
