"""Number types of the file formats: finite floats that refuse YAML booleans."""

from __future__ import annotations

from decimal import Decimal, InvalidOperation
from typing import Annotated, Any

from pydantic import AfterValidator, BaseModel, BeforeValidator, ConfigDict, Field
from pydantic_core import PydanticCustomError


def no_bool(v: Any) -> Any:
    """YAML turns yes/no/on/off/true/false into booleans; pydantic would read them as 1 and 0."""
    if isinstance(v, bool):
        raise PydanticCustomError("number_not_bool", "must be a number, not a boolean")
    return v


def whole(v: Any) -> Any:
    """A whole number written as 1e6 (YAML text), 1.0e18 or 2000.0 as that integer."""
    no_bool(v)
    if isinstance(v, str | float):
        try:
            d = Decimal(v.strip() if isinstance(v, str) else repr(v))
        except (InvalidOperation, ValueError):
            return v
        if d.is_finite() and abs(d) < Decimal(10) ** 30 and d == d.to_integral_value():
            return int(d)
    return v


class Closed(BaseModel):
    """A model of a file format: unknown keys refused, defaults validated."""

    model_config = ConfigDict(extra="forbid", validate_default=True)


def _file_name(v: str) -> str:
    from dpctl.paths import name_problem

    why = name_problem(v)
    if why is not None:
        raise ValueError(why)
    return v


#: a name that becomes a file name (`dpctl.paths.name_problem`)
FileName = Annotated[str, Field(min_length=1), AfterValidator(_file_name)]


#: the largest whole number a file may give (a signed 64-bit integer: Parquet, numpy)
INT_MAX = 2**63 - 1


def _no_negative_zero(v: float) -> float:
    """-0.0 read as 0.0 (numpy's uniform(-w, w) refuses w = -0.0)."""
    return v + 0.0


_Z = AfterValidator(_no_negative_zero)
# limits before the BeforeValidator: the JSON Schema then exports them as minimum / ...
Finite = Annotated[float, Field(allow_inf_nan=False), BeforeValidator(no_bool), _Z]
Positive = Annotated[float, Field(gt=0, allow_inf_nan=False), BeforeValidator(no_bool), _Z]
NonPositive = Annotated[float, Field(le=0, allow_inf_nan=False), BeforeValidator(no_bool), _Z]
NonNegative = Annotated[float, Field(ge=0, allow_inf_nan=False), BeforeValidator(no_bool), _Z]
#: a whole number (fields bound it with le=..., at most INT_MAX, so that it never wraps)
Int = Annotated[int, BeforeValidator(whole)]
