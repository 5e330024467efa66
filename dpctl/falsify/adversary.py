"""From decision variables in [0, 1]^n to a scenario: the adversary's choices, made physical.

Rate limits hold by construction, so every candidate is admissible: with a maximum turn rate R
and pieces of p seconds, piece k's direction is piece k-1's plus (2u - 1) * R * p (and likewise
for the speed). Ranges that are a single value take no decision variable.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pydantic import ValidationError

from dpctl.errors import InputError, Problem
from dpctl.falsify.models import MAX_PIECES, CurrentAdversary, FalsifySpec, Loaded
from dpctl.scenario.loader import error_message, error_path
from dpctl.scenario.models import Scenario
from dpctl.sweep.expand import apply_values


@dataclass(frozen=True)
class Variable:
    """One decision variable: its name and the physical quantity it sets."""

    name: str
    what: str


@dataclass
class CurrentPlan:
    """How the current adversary's variables become a schedule."""

    adv: CurrentAdversary
    n_points: int  # schedule rows
    piece_s: float
    speed: tuple[float, float]

    @property
    def full_circle(self) -> bool:
        lo, hi = self.adv.direction_deg
        return hi - lo >= 360.0

    def variables(self) -> list[Variable]:
        a = self.adv
        return (self._walk_variables(*a.direction_deg, a.max_turn_rate_degps, "dir",
                                     "direction", "deg", "turn", "turn")
                + self._walk_variables(*self.speed, a.max_speed_rate_mps2, "speed", "speed",
                                       "m/s", "dspeed", "speed change"))

    def _walk_variables(self, lo: float, hi: float, rate: float | None, name: str, what: str,
                        unit: str, step: str, step_what: str) -> list[Variable]:
        """The variables `_walk` reads for one quantity: none when its range is a point, a
        value per piece without a rate limit, else the first value and a step per piece."""
        n = self.n_points
        if hi <= lo:
            return []
        if rate is None:
            return [Variable(f"{name}[{k}]", f"{what} of piece {k}, {unit}") for k in range(n)]
        return [Variable(f"{name}[0]", f"{what} of piece 0, {unit}"),
                *(Variable(f"{step}[{k}]", f"{step_what} into piece {k}")
                  for k in range(1, n))]

    def _walk(self, u: np.ndarray, lo: float, hi: float, rate: float | None, clip: bool
              ) -> tuple[np.ndarray, int]:
        n = self.n_points
        if hi <= lo:
            return np.full(n, lo), 0
        if rate is None:
            return lo + u[:n] * (hi - lo), n
        out = np.empty(n)
        out[0] = lo + u[0] * (hi - lo)
        step = rate * self.piece_s
        with np.errstate(over="ignore", invalid="ignore"):  # inf/NaN: the scenario refuses it
            for k in range(1, n):
                v = out[k - 1] + (2.0 * u[k] - 1.0) * step
                out[k] = min(max(v, lo), hi) if clip else v
        return out, n

    def rows(self, u: np.ndarray) -> tuple[list[list[float]], int]:
        """Schedule rows [t_s, speed_mps, direction_deg] and how many variables were used."""
        a = self.adv
        dirs, nd = self._walk(u, *a.direction_deg, a.max_turn_rate_degps, not self.full_circle)
        speeds, ns = self._walk(u[nd:], *self.speed, a.max_speed_rate_mps2, True)
        rows = [[float(k * self.piece_s), float(speeds[k]), float(dirs[k])]
                for k in range(self.n_points)]
        return rows, nd + ns


@dataclass
class SearchSpace:
    """A falsification problem: the base scenario's data and the decision space."""

    loaded: Loaded
    variables: list[Variable] = field(default_factory=list)
    current: CurrentPlan | None = None
    fixed: dict[str, Any] = field(default_factory=dict)

    @property
    def spec(self) -> FalsifySpec:
        return self.loaded.spec

    @property
    def dim(self) -> int:
        return len(self.variables)

    def physical(self, u: np.ndarray) -> dict[str, Any]:
        """Dotted scenario path -> value chosen by u (the current as schedule rows)."""
        u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
        out: dict[str, Any] = dict(self.fixed)
        i = 0
        if self.current is not None:
            rows, used = self.current.rows(u)
            out["current"] = rows
            i += used
        ini = self.spec.adversary.initial
        if ini is not None:
            if ini.annulus is not None:
                a = ini.annulus
                r = math.sqrt(a.r_min_m**2 + u[i] * (a.r_max_m**2 - a.r_min_m**2))
                th = 2.0 * math.pi * u[i + 1]
                out["initial.x"], out["initial.y"] = r * math.cos(th), r * math.sin(th)
                i += 2
            elif ini.box is not None:
                for k, (lo, hi) in zip(("initial.x", "initial.y"), (ini.box.x, ini.box.y),
                                       strict=True):
                    out[k] = lo + u[i] * (hi - lo) if hi > lo else lo
                    i += hi > lo
            if ini.psi_deg is not None:
                lo, hi = ini.psi_deg
                out["initial.psi_deg"] = lo + u[i] * (hi - lo) if hi > lo else lo
                i += hi > lo
        for p, (lo, hi) in self.spec.adversary.parameters.items():
            if hi > lo:
                out[p] = lo + u[i] * (hi - lo)
                i += 1
        return out

    def data_of(self, phys: dict[str, Any], name: str, description: str) -> dict[str, Any]:
        """The scenario mapping of physical choices (see `physical`)."""
        phys = dict(phys)
        rows = phys.pop("current", None)
        data = apply_values(self.loaded.base_data, phys)
        if rows is not None:
            assert self.current is not None
            data["current"] = {
                "speed_mps": rows[0][1], "direction_deg": rows[0][2],
                "variation": {"kind": "schedule", "schedule": {
                    "interpolation": self.current.adv.interpolation, "rows": rows}},
            }
        data["name"] = name
        data["description"] = description
        return data

    def scenario(self, u: np.ndarray, name: str, description: str = "") -> Scenario:
        """The validated scenario the decision variables u choose."""
        return Scenario.model_validate(self.data_of(self.physical(u), name, description))


def _current_plan(loaded: Loaded, adv: CurrentAdversary, problems: list[Problem]
                  ) -> CurrentPlan | None:
    base = Scenario.model_validate(loaded.base_data)
    smap = loaded.smap
    loc = ("falsify", "adversary", "current")
    duration = base.simulation.duration_s
    if adv.pieces is not None:
        n, piece = adv.pieces, duration / adv.pieces
    else:
        assert adv.piece_s is not None
        implied = duration / adv.piece_s
        if not implied <= MAX_PIECES:
            line, col = smap.position((*loc, "piece_s"))
            problems.append(Problem(smap.file, line, col, ".".join((*loc, "piece_s")), (
                f"implies {implied:.4g} pieces over the {duration:g} s run; at most "
                f"{MAX_PIECES:,}: give piece_s >= {duration / MAX_PIECES:g}")))
            return None
        n, piece = max(1, math.ceil(implied - 1e-9)), adv.piece_s
    if adv.interpolation == "linear":
        n += 1  # n pieces between n + 1 nodes
    c = base.controller
    if adv.speed_mps is not None:
        speed = (float(adv.speed_mps[0]), float(adv.speed_mps[1]))
    elif c.vmax_mps is not None:
        speed = (0.0, float(c.vmax_mps))
    else:
        line, col = smap.position(loc, key=True)
        problems.append(Problem(smap.file, line, col, ".".join(loc), (
            "the controller has no vmax_mps to bound the current by; give speed_mps: [lo, hi]")))
        return None
    if (not c.knows_current and c.vmax_mps is not None and speed[1] > c.vmax_mps
            and not adv.allow_inadmissible):
        line, col = smap.position((*loc, "speed_mps"))
        problems.append(Problem(smap.file, line, col, ".".join((*loc, "speed_mps")), (
            f"reaches {speed[1]:g} m/s, above the controller's bound vmax_mps = "
            f"{c.vmax_mps:g}: such currents are outside the paper's guarantee; lower it or set "
            "allow_inadmissible: true")))
    return CurrentPlan(adv, n, piece, speed)


def build_problem(loaded: Loaded) -> SearchSpace:
    """The decision space of a loaded falsification file; InputError if it is empty."""
    spec: FalsifySpec = loaded.spec
    adv = spec.adversary
    problems: list[Problem] = []
    prob = SearchSpace(loaded)
    if adv.current is not None:
        prob.current = _current_plan(loaded, adv.current, problems)
        if prob.current is not None:
            prob.variables += prob.current.variables()
    ini = adv.initial
    if ini is not None:
        if ini.annulus is not None:
            prob.variables += [Variable("initial.r", "start distance, m"),
                               Variable("initial.bearing", "start bearing")]
        elif ini.box is not None:
            for k, (lo, hi) in (("initial.x", ini.box.x), ("initial.y", ini.box.y)):
                if hi > lo:
                    prob.variables.append(Variable(k, "start position, m"))
        if ini.psi_deg is not None and ini.psi_deg[1] > ini.psi_deg[0]:
            prob.variables.append(Variable("initial.psi_deg", "start heading, deg"))
    for p, (lo, hi) in adv.parameters.items():
        if hi > lo:
            prob.variables.append(Variable(p, p))
        else:
            prob.fixed[p] = lo
    if not problems and not prob.variables:
        line, col = loaded.smap.position(("falsify", "adversary"), key=True)
        problems.append(Problem(loaded.file, line, col, "falsify.adversary",
                                "every range is a single value: nothing to search; widen one"))
    if problems:
        raise InputError(problems)
    return prob


def check_adversary(loaded: Loaded) -> None:
    """Every corner (u = 0, 1/2, 1) must be a valid scenario; else positioned problems."""
    prob = build_problem(loaded)
    smap = loaded.smap
    problems: list[Problem] = []
    for corner in (0.0, 0.5, 1.0):
        u = np.full(prob.dim, corner)
        try:
            prob.scenario(u, loaded.name)
        except ValidationError as exc:
            for e in exc.errors(include_url=False):
                where = error_path(e)
                top = where.split(".")[0]
                loc: tuple[Any, ...] = ("falsify", "adversary")
                params = [p for p in loaded.spec.adversary.parameters
                          if where.startswith(p) or p.startswith(where)]
                if params:
                    loc = (*loc, "parameters", params[0])
                elif top in ("current", "initial"):
                    loc = (*loc, top)
                line, col = smap.position(loc)
                msg = error_message(dict(e))
                problems.append(Problem(loaded.file, line, col, ".".join(map(str, loc)), (
                    f"with every decision variable at {corner:g} the scenario is invalid: "
                    f"{where}: {msg}")))
        if problems:
            break
    if problems:
        raise InputError(sorted(set(problems), key=lambda p: (p.line, p.col)))
