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


# The limits come before the BeforeValidator: on the float itself they are pydantic's own
# constraints, which the JSON Schema exports as minimum / exclusiveMinimum / ... (after it,
# pydantic could only export its private `gt` / `ge` keywords, which no validator knows).
Finite = Annotated[float, Field(allow_inf_nan=False), BeforeValidator(no_bool)]
Positive = Annotated[float, Field(gt=0, allow_inf_nan=False), BeforeValidator(no_bool)]
NonPositive = Annotated[float, Field(le=0, allow_inf_nan=False), BeforeValidator(no_bool)]
NonNegative = Annotated[float, Field(ge=0, allow_inf_nan=False), BeforeValidator(no_bool)]
Int = Annotated[int, BeforeValidator(no_bool)]
