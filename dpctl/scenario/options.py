"""Scenario options beyond the paper (actuator limits, sensors, model error, realistic currents),
all off by default: a scenario without them simulates the paper's setting bit for bit."""

from __future__ import annotations

import csv
import io
import math
import re
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal

from pydantic import BeforeValidator, Field, PrivateAttr, create_model, model_validator
from pydantic_core import PydanticCustomError

from dpctl.scenario.files import read_text
from dpctl.scenario.types import Closed as _Strict
from dpctl.scenario.types import Finite, NonNegative, Positive, no_bool

# -- actuators --------------------------------------------------------------------------------

class Actuators(_Strict):
    """Thruster limits. Magnitude limits saturate the commanded torques; rate limits bound how
    fast the applied torques change between control samples (they need
    controller.sample_rate_hz). The log carries both the commanded and the applied torques."""

    tau_u_max_n: Positive | None = Field(None, description="|tau_u| limit, N")
    tau_r_max_nm: Positive | None = Field(None, description="|tau_r| limit, N m")
    tau_u_rate_nps: Positive | None = Field(None, description="|d tau_u / dt| limit, N/s")
    tau_r_rate_nmps: Positive | None = Field(None, description="|d tau_r / dt| limit, N m/s")


# -- sensors ----------------------------------------------------------------------------------

#: sensor channels in kernel order (see dpctl.core.layout, S_SENSOR_STD) -> factor to SI units
SENSOR_SI = {"x_m": 1.0, "y_m": 1.0, "psi_deg": math.pi / 180, "u_r_mps": 1.0, "v_r_mps": 1.0,
             "r_degps": math.pi / 180, "u_mps": 1.0, "v_mps": 1.0}
SENSOR_CHANNELS = tuple(SENSOR_SI)
SENSOR_TO_SI = tuple(SENSOR_SI.values())


def _per_channel(name: str, doc: str, number: Any, descriptions: dict[str, str]
                 ) -> type[_Strict]:
    """A model of one `number` per sensor channel, 0 by default."""
    fields: dict[str, Any] = {ch: (number, Field(0.0, description=descriptions.get(ch)))
                              for ch in SENSOR_CHANNELS}
    return create_model(name, __base__=_Strict, __doc__=doc, __module__=__name__, **fields)


if TYPE_CHECKING:
    SensorNoise = _Strict
    SensorBias = _Strict
else:
    SensorNoise = _per_channel(
        "SensorNoise", "White-noise standard deviation per measured channel (drawn at each "
        "control sample).", NonNegative, {"u_mps": "surge velocity over ground (body frame)",
                                          "v_mps": "sway velocity over ground (body frame)"})
    SensorBias = _per_channel("SensorBias", "Constant bias per measured channel.", Finite, {})


class Sensors(_Strict):
    """Measurements = truth + white noise + constant bias, seen by the controller only (the
    verdict is judged on the true state). Needs controller.sample_rate_hz: noise is drawn once
    per control sample."""

    noise_std: SensorNoise = Field(default_factory=SensorNoise)
    bias: SensorBias = Field(default_factory=SensorBias)
    seed: int = Field(0, ge=0, le=2**63 - 1,
                      description="seed of numpy's default_rng for the noise")


# -- model error ------------------------------------------------------------------------------

_PCT = re.compile(r"^\s*([+-]?\d+(?:\.\d*)?(?:[eE][+-]?\d+)?)\s*%?\s*$")


def _percent(v: Any) -> Any:
    """Accept 20, -15.5, '+20 %' or '20%' as percentages."""
    no_bool(v)
    if isinstance(v, str):
        m = _PCT.match(v)
        if not m:
            raise PydanticCustomError(
                "percent", "must be a percentage such as 20, -15 or '+20 %'")
        return float(m.group(1))
    return v


Percent = Annotated[float, Field(gt=-100, allow_inf_nan=False), BeforeValidator(_percent)]


class ModelErrorPct(_Strict):
    """Relative error of the controller's model against the plant, in percent: the controller
    uses plant_value * (1 + pct / 100). E.g. m22: +20 % (or 20)."""

    m11: Percent | None = None
    m22: Percent | None = None
    m33: Percent | None = None
    Xu: Percent | None = None
    Xuu: Percent | None = None
    Nr: Percent | None = None
    Nrr: Percent | None = None


# -- currents ---------------------------------------------------------------------------------

class GaussMarkovSpeed(_Strict):
    """First-order Gauss-Markov deviation of the speed from current.speed_mps."""

    time_constant_s: Positive = Field(description="correlation time T, s")
    sigma_mps: NonNegative = Field(description="stationary standard deviation, m/s")
    min_mps: NonNegative = Field(0.0, description="lower limit of the speed, m/s")
    max_mps: Positive | None = Field(None, description="upper limit of the speed, m/s")


class GaussMarkovDirection(_Strict):
    """First-order Gauss-Markov deviation of the direction from current.direction_deg."""

    time_constant_s: Positive = Field(description="correlation time T, s")
    sigma_deg: NonNegative = Field(description="stationary standard deviation, deg")
    max_deviation_deg: Positive | None = Field(
        None, description="limit on |deviation| from the nominal direction, deg")


class GaussMarkov(_Strict):
    """Slowly varying current as marine simulators model it: d' = -d / T + w, sampled exactly
    every sample_s seconds (starting at the nominal value) and interpolated linearly."""

    speed: GaussMarkovSpeed | None = None
    direction: GaussMarkovDirection | None = None
    sample_s: Positive = Field(0.1, description="sampling period of the process, s")
    seed: int = Field(0, ge=0, le=2**63 - 1, description="seed of numpy's default_rng")


class Schedule(_Strict):
    """An explicit current schedule: rows of [t_s, speed_mps, direction_deg], inline or from a
    CSV file (header t_s,speed_mps,direction_deg; path relative to the scenario file)."""

    interpolation: Literal["hold", "linear"] = Field(
        "hold", description="hold: piecewise constant from each row on; linear: interpolate")
    rows: list[tuple[Finite, NonNegative, Finite]] | None = Field(
        None, description="[[t_s, speed_mps, direction_deg], ...], first t_s = 0, increasing")
    file: str | None = Field(None, description="CSV file with the rows instead")
    #: the CSV file the rows were read from (set by the loader)
    _source: str | None = PrivateAttr(None)

    @model_validator(mode="after")
    def _check(self) -> Schedule:
        if (self.rows is None) == (self.file is None):
            raise ValueError("give the schedule either as rows or as a file, not both")
        if self.rows is not None:
            check_schedule_rows(self.rows)
        return self


def check_schedule_rows(rows: list[tuple[float, float, float]]) -> None:
    if not rows:
        raise ValueError("the schedule has no rows")
    if rows[0][0] != 0.0:
        raise ValueError(f"the schedule must start at t_s = 0 (first row has {rows[0][0]})")
    for (t0, *_), (t1, *_) in zip(rows, rows[1:], strict=False):
        if t1 <= t0:
            raise ValueError(f"schedule times must increase (t_s {t1} follows {t0})")


#: a schedule CSV larger than this is refused before it is read (bytes)
MAX_SCHEDULE_BYTES = 256 * 2**20


#: the columns of a schedule CSV, in order
SCHEDULE_COLUMNS = ("t_s", "speed_mps", "direction_deg")


def _bad_cell(rec: list[str]) -> int | None:
    """1-based column of the first cell that is not a finite number (speed >= 0), or None."""
    for col, cell in enumerate(rec, 1):
        try:
            v = float(cell)
        except ValueError:
            return col
        if not math.isfinite(v) or (col == 2 and v < 0):
            return col
    return None


def read_schedule_csv(path: Path, max_rows: int | None = None
                      ) -> list[tuple[float, float, float]]:
    """Rows of a schedule CSV (at most MAX_SCHEDULE_BYTES, `max_rows` rows); ValueError naming
    the line that is wrong."""
    text = read_text(path, max_bytes=MAX_SCHEDULE_BYTES, what="schedule CSV")
    reader = csv.reader(io.StringIO(text))
    rows: list[tuple[float, float, float]] = []
    try:
        for lineno, rec in enumerate(reader, 1):
            if not rec or all(not c.strip() for c in rec) or rec[0].lstrip().startswith("#"):
                continue
            if lineno == 1 and not _is_number(rec[0]):
                continue  # header
            if len(rec) != 3:
                raise ValueError(f"{path}:{lineno}: expected 3 columns "
                                 f"{','.join(SCHEDULE_COLUMNS)}, got {len(rec)}")
            bad = _bad_cell(rec)
            if bad is not None:
                raise ValueError(f"{path}:{lineno}:{bad}: column {bad} "
                                 f"({SCHEDULE_COLUMNS[bad - 1]}) is not a finite number"
                                 f"{' >= 0' if bad == 2 else ''}")
            t, v, d = (float(c) for c in rec)
            rows.append((t, v, d))
            if max_rows is not None and len(rows) > max_rows:
                raise ValueError(f"{path}:{lineno}: more than simulation.max_current_samples = "
                                 f"{max_rows} rows; shorten the schedule (or raise the limit)")
    except csv.Error as exc:
        raise ValueError(f"{path}:{reader.line_num}: not CSV ({exc})") from None
    check_schedule_rows(rows)
    return rows


def _is_number(s: str) -> bool:
    try:
        float(s.lstrip("\ufeff"))
    except ValueError:
        return False
    return True
