"""The base of every configuration model (scenario tables and component configs)."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, ValidationError
from pydantic_core import InitErrorDetails, PydanticCustomError

__all__ = ["ConfigModel", "error_key", "error_message", "keyed_error"]


class ConfigModel(BaseModel):
    """Common configuration: unknown keys are errors, no type coercion, no NaN/inf, frozen."""

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, frozen=True)


_BOUNDS = {
    "greater_than": ("gt", ">"),
    "greater_than_equal": ("ge", "≥"),
    "less_than": ("lt", "<"),
    "less_than_equal": ("le", "≤"),
}


def error_key(exc: ValidationError, table: str, *, skip: int = 0) -> str:
    """The key (``"<table>.<key>"``) of the first error of a config, as :func:`error_message`
    names it (``SlaftError.key``: the scenario loader maps it to a line)."""
    err = exc.errors(include_url=False)[0]
    if err["type"] == "union_tag_invalid":
        return f"{table}.scheme"
    return ".".join([table, *(str(x) for x in err["loc"][skip:])])


def error_message(exc: ValidationError, table: str, *, skip: int = 0) -> str:
    """One line ``"<table>.<key> must be ..., got ..."`` for the first error of a config
    (``skip``: leading location parts to drop, e.g. a discriminated union's tag)."""
    err = exc.errors(include_url=False)[0]
    key = ".".join([table, *(str(x) for x in err["loc"][skip:])])
    t, v, ctx = err["type"], err.get("input"), err.get("ctx") or {}
    if t in ("float_type", "float_parsing"):
        return f"{key} must be a number, got {v!r}"
    if t in ("int_type", "int_parsing", "int_from_float"):
        return f"{key} must be an integer, got {v!r}"
    if t == "finite_number":
        return f"{key} must be finite, got {v!r}"
    if t == "bool_type":
        return f"{key} must be true or false, got {v!r}"
    if t in _BOUNDS:
        name, word = _BOUNDS[t]
        return f"{key} must be {word} {ctx.get(name):g}, got {v!r}"
    if t == "union_tag_invalid":
        return f"{key}.scheme must be one of {ctx.get('expected_tags')}, got {ctx.get('tag')!r}"
    if t == "literal_error":
        return f"{key} must be {ctx.get('expected')}, got {v!r}"
    if t == "extra_forbidden":
        return f"{key} is not a key of this component (see docs/scenarios.md)"
    msg = str(err["msg"]).removeprefix("Value error, ")
    return msg if msg.startswith(key) else f"{key}: {msg}"


def keyed_error(model: BaseModel, key: str, kind: str, msg: str) -> ValidationError:
    """A validation error of a check across keys, located at ``key`` of ``model`` (raised by
    a model validator: the error then names that key, and the scenario loader its line)."""
    err = PydanticCustomError(kind, msg)
    return ValidationError.from_exception_data(
        type(model).__name__, [InitErrorDetails(type=err, loc=(key,), input=getattr(model, key))]
    )
