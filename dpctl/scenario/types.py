"""Number types of the file formats: finite floats that refuse YAML booleans."""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import BeforeValidator, Field
from pydantic_core import PydanticCustomError


def no_bool(v: Any) -> Any:
    """YAML turns yes/no/on/off/true/false into booleans; pydantic would read them as 1 and 0."""
    if isinstance(v, bool):
        raise PydanticCustomError("number_not_bool", "must be a number, not a boolean")
    return v


_Num = Annotated[float, BeforeValidator(no_bool)]
Finite = Annotated[_Num, Field(allow_inf_nan=False)]
Positive = Annotated[_Num, Field(gt=0, allow_inf_nan=False)]
NonPositive = Annotated[_Num, Field(le=0, allow_inf_nan=False)]
NonNegative = Annotated[_Num, Field(ge=0, allow_inf_nan=False)]
Int = Annotated[int, BeforeValidator(no_bool)]
