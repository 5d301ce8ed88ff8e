"""The vocabulary of balancectl's settings models (the scenario schema's and each controller's,
balancectl/controllers/*_settings.py): numbers, booleans, vectors and gains that validate with
finished human text, and the base model that forbids unknown keys.

Validators raise ``PydanticCustomError("scenario", ...)`` with finished text (and optionally a
sub-``key``), which ``balancectl.scenario.loader`` turns into ``file:line key: message`` issues.
Light on purpose (pydantic only): the scenario layer and the controllers' settings import it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Annotated, Any

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, WithJsonSchema
from pydantic_core import PydanticCustomError


class SettingsModel(BaseModel):
    """A settings model: unknown keys are errors."""

    model_config = ConfigDict(extra="forbid")


def show(value: Any, limit: int = 200) -> str:
    """``value`` written as in YAML (``true``, ``null``, ``[50, -1]``), strings quoted; cut to
    about ``limit`` characters (``...``), without writing out what is cut."""
    text = _show(value, limit)
    return text if len(text) <= limit else text[:limit] + "..."


def _show(value: Any, limit: int) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "null"
    if isinstance(value, (list, tuple, dict)):
        items = value.items() if isinstance(value, dict) else value
        parts: list[str] = []
        used = 0
        for item in items:
            if used > limit:
                parts.append("...")
                break
            if isinstance(value, dict):
                k, v = item
                part = f"{k}: {_show(v, limit - used)}"
            else:
                part = _show(item, limit - used)
            parts.append(part)
            used += len(part) + 2
        open_, close = ("{", "}") if isinstance(value, dict) else ("[", "]")
        return open_ + ", ".join(parts) + close
    if isinstance(value, float) and not math.isfinite(value):
        return ".nan" if math.isnan(value) else ("-.inf" if value < 0 else ".inf")
    text = repr(value)
    return text if len(text) <= limit else text[: max(limit, 0)] + "..."


def fail(message: str, key: str | None = None) -> PydanticCustomError:
    """A validation error with finished text; ``key`` (dotted) is appended to the error's path."""
    return PydanticCustomError("scenario", "{message}", {"message": message, "key": key})


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _number(value: Any) -> float:
    if not _is_number(value):
        raise fail(f"expected a number, got {show(value)}")
    return float(value)


def _integer(value: Any) -> int:
    if not isinstance(value, int) or isinstance(value, bool):
        raise fail(f"expected an integer, got {show(value)}")
    return value


def _boolean(value: Any) -> bool:
    if not isinstance(value, bool):
        raise fail(f"expected true or false, got {show(value)}")
    return value


def _vec3(value: Any) -> list[float]:
    if not (isinstance(value, list) and len(value) == 3 and all(map(_is_number, value))):
        raise fail(f"expected 3 finite numbers [x, y, z], got {show(value)}")
    return [float(v) for v in value]


Number = Annotated[float, BeforeValidator(_number)]
Positive = Annotated[float, Field(gt=0), BeforeValidator(_number)]
Integer = Annotated[int, BeforeValidator(_integer)]
Boolean = Annotated[bool, BeforeValidator(_boolean)]
Vec3 = Annotated[list[float], BeforeValidator(_vec3), Field(min_length=3, max_length=3)]


def _gain_validator(n: int | None, allow_zero: bool) -> Callable[[Any], Any]:
    """Check a gain: a scalar (broadcast), a list of ``n`` numbers (any length if ``n`` is None,
    checked later by ``check_length``), or, for ``n`` None, a mapping joint name -> number."""
    word = "nonnegative" if allow_zero else "positive"

    def ok(v: Any) -> bool:
        return _is_number(v) and (v >= 0 if allow_zero else v > 0)

    def validate(value: Any) -> float | list[float] | dict[str, float]:
        if isinstance(value, list):
            if (n is None and not value) or (n is not None and len(value) != n):
                count = f"{n} {word} numbers" if n else f"a non-empty list of {word} numbers"
                raise fail(f"expected {count}, got {show(value)}")
            if not all(map(ok, value)):
                count = f"{n} {word} numbers" if n else f"a list of {word} numbers"
                raise fail(f"expected {count}, got {show(value)}")
            return [float(v) for v in value]
        if isinstance(value, dict) and n is None:
            for joint, v in value.items():
                if not isinstance(joint, str) or not ok(v):
                    raise fail(f"joint {show(joint)}: expected a {word} number, got {show(v)}")
            return {joint: float(v) for joint, v in value.items()}
        if _is_number(value):
            if not ok(value):
                raise fail(f"expected a {word} number, got {show(value)}")
            return float(value)
        shapes = f"a list of {n} {word} numbers" if n else "a list or a mapping joint -> number"
        raise fail(f"expected a {word} number or {shapes}, got {show(value)}")

    return validate


def _gain_schema(n: int | None, allow_zero: bool = False) -> WithJsonSchema:
    """The JSON schema of a gain: the shapes it accepts."""
    number = {"type": "number", "minimum" if allow_zero else "exclusiveMinimum": 0}
    array: dict[str, Any] = {"type": "array", "items": number, "minItems": n or 1}
    shapes: list[dict[str, Any]] = [number, {**array, "maxItems": n} if n else array]
    if n is None:
        shapes.append({"type": "object", "additionalProperties": number})
    return WithJsonSchema({"anyOf": shapes})


Gain3 = Annotated[float | list[float], BeforeValidator(_gain_validator(3, False)), _gain_schema(3)]
# Zero is meaningful for an integral gain: no integral action.
Gain3OrZero = Annotated[
    float | list[float], BeforeValidator(_gain_validator(3, True)), _gain_schema(3, True)
]
Gain6 = Annotated[float | list[float], BeforeValidator(_gain_validator(6, False)), _gain_schema(6)]
GainN = Annotated[
    float | list[float] | dict[str, float],
    BeforeValidator(_gain_validator(None, False)),
    _gain_schema(None),
]


def gain_field(description: str) -> Any:
    """An optional gain field: None means the robot's default (``models/<robot>.yaml``)."""
    return Field(default=None, description=f"{description} null = robot default.")
