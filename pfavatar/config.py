"""Typed, strict configs: YAML dicts -> frozen dataclasses, with errors that name key and value.

Each stage declares a dataclass (its schema); `from_dict` checks every key and type, rejects
unknown keys, and fills defaults. Nested (and generic) dataclasses, tuples, lists, dicts,
Optional and Literal are supported. Bounds are declared on the type with annotated-types,
`Annotated[int, Ge(1)]`, and read both here and by the JSON schema (pfavatar.config_schema).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import types
import typing
from typing import Annotated, Any, Literal, TypeVar, get_args, get_origin

import annotated_types as at

from pfavatar.errors import ConfigError

T = TypeVar("T")

# The common bounds, by meaning (others are written out: `Annotated[int, Ge(64)]`).
Fraction = Annotated[float, at.Interval(ge=0, le=1)]  # probabilities, shares, confidences
Positive = Annotated[float, at.Gt(0)]  # lengths, learning rates, scales
NonNegative = Annotated[float, at.Ge(0)]  # loss weights, margins, "0 = off" thresholds
Count = Annotated[int, at.Ge(1)]  # steps, sizes, batch sizes
NonNegativeInt = Annotated[int, at.Ge(0)]  # seeds, "every N steps (0 = never)"
Elevation = Annotated[float, at.Interval(ge=-90, le=90)]  # degrees above the horizon
FieldOfView = Annotated[float, at.Interval(gt=0, lt=180)]  # degrees


def bounds(metadata: tuple) -> list[at.BaseMetadata]:
    """The Ge/Gt/Le/Lt constraints of an `Annotated` type's metadata (Interval unpacked)."""
    out = []
    for item in metadata:
        for bound in item if isinstance(item, at.GroupedMetadata) else (item,):
            if not isinstance(bound, (at.Ge, at.Gt, at.Le, at.Lt)):
                raise TypeError(f"unsupported config constraint {bound!r}")
            out.append(bound)
    return out


def _check_bounds(value: Any, metadata: tuple, key: str) -> None:
    for bound in bounds(metadata):
        if isinstance(bound, at.Ge) and not value >= bound.ge:
            raise ConfigError(f"{key}: {value!r} is below the minimum {bound.ge}")
        if isinstance(bound, at.Gt) and not value > bound.gt:
            raise ConfigError(f"{key}: {value!r} must be greater than {bound.gt}")
        if isinstance(bound, at.Le) and not value <= bound.le:
            raise ConfigError(f"{key}: {value!r} is above the maximum {bound.le}")
        if isinstance(bound, at.Lt) and not value < bound.lt:
            raise ConfigError(f"{key}: {value!r} must be less than {bound.lt}")


def field_types(tp: Any) -> tuple[type, dict[str, Any]]:
    """The dataclass of `tp` and its field types (bounds kept); for a parametrized generic
    dataclass, e.g. `ScheduleConfig[Annotated[float, Gt(0)]]`, its type variables are bound."""
    cls = get_origin(tp) or tp
    hints = typing.get_type_hints(cls, include_extras=True)
    binding = dict(zip(getattr(cls, "__parameters__", ()), get_args(tp)))
    if binding:
        hints = {name: _bind(h, binding) for name, h in hints.items()}
    return cls, hints


def _bind(tp: Any, binding: dict) -> Any:
    if isinstance(tp, TypeVar):
        return binding.get(tp, tp)
    params = getattr(tp, "__parameters__", ())
    return tp[tuple(binding.get(p, p) for p in params)] if params else tp


def is_config_class(tp: Any) -> bool:
    """A (possibly parametrized) dataclass."""
    return dataclasses.is_dataclass(get_origin(tp) or tp) and isinstance(get_origin(tp) or tp, type)


def _convert(tp: Any, value: Any, key: str) -> Any:
    """`value` checked against type `tp` (and converted: lists to tuples, ints to floats), or a
    ConfigError naming `key`."""
    origin = get_origin(tp)
    if tp is Any:
        return value
    if isinstance(tp, TypeVar):  # a generic dataclass used unparametrized
        return _convert(tp.__bound__ or Any, value, key)
    if origin is Annotated:
        base, *metadata = get_args(tp)
        value = _convert(base, value, key)
        _check_bounds(value, tuple(metadata), key)
        return value
    if origin is typing.Union or origin is types.UnionType:
        return _convert_union(tp, value, key)
    if origin is Literal:
        if value not in get_args(tp):
            raise ConfigError(f"{key}: {value!r} is not one of {list(get_args(tp))}")
        return value
    if is_config_class(tp):
        if isinstance(value, origin or tp):
            return value
        if not isinstance(value, dict):
            raise ConfigError(f"{key}: expected a mapping, got {value!r}")
        return from_dict(tp, value, prefix=key)
    if origin in (tuple, list):
        return _convert_sequence(tp, value, key)
    if origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(f"{key}: expected a mapping, got {value!r}")
        ktp, vtp = get_args(tp) or (Any, Any)
        return {_convert(ktp, k, key): _convert(vtp, v, f"{key}.{k}") for k, v in value.items()}
    return _convert_scalar(tp, value, key)


def _convert_union(tp: Any, value: Any, key: str) -> Any:
    """The first member of the union `value` converts to; else the most telling member's error."""
    args = get_args(tp)
    if value is None and type(None) in args:
        return None
    errors = []
    for arg in args:
        if arg is type(None):
            continue
        try:
            return _convert(arg, value, key)
        except ConfigError as exc:
            # a mapping's real mistake is inside it: report the structured member's error
            structured = is_config_class(arg) or get_origin(arg) is dict
            errors.insert(0, str(exc)) if structured and isinstance(value, dict) else errors.append(str(exc))
    raise ConfigError(errors[0] if errors else f"{key}: invalid value {value!r}")


def _convert_sequence(tp: Any, value: Any, key: str) -> tuple | list:
    """A list or tuple (fixed-length `tuple[a, b]` or variadic `tuple[a, ...]` / `list[a]`)."""
    if not isinstance(value, (list, tuple)):
        raise ConfigError(f"{key}: expected a list, got {value!r}")
    args = get_args(tp)
    if get_origin(tp) is tuple and args and args[-1] is not Ellipsis:
        if len(args) != len(value):
            raise ConfigError(f"{key}: expected {len(args)} items, got {value!r}")
        items = [_convert(a, v, f"{key}[{i}]") for i, (a, v) in enumerate(zip(args, value))]
    else:
        item_tp = args[0] if args else Any
        items = [_convert(item_tp, v, f"{key}[{i}]") for i, v in enumerate(value)]
    return tuple(items) if get_origin(tp) is tuple else items


_SCALARS = {bool: (bool, "true/false"), int: (int, "an integer"), float: ((int, float), "a number"), str: (str, "a string")}


def _convert_scalar(tp: Any, value: Any, key: str) -> Any:
    """bool, int, float (an int is accepted and converted) or str; a bool is never a number."""
    if tp not in _SCALARS:
        raise TypeError(f"unsupported config type {tp!r} for {key}")
    kinds, words = _SCALARS[tp]
    if not isinstance(value, kinds) or (tp is not bool and isinstance(value, bool)):
        raise ConfigError(f"{key}: expected {words}, got {value!r}")
    return float(value) if tp is float else value


def from_dict(cls: type[T], data: dict | None, prefix: str = "") -> T:
    """Build dataclass `cls` from `data`; unknown keys and wrong types raise ConfigError."""
    data = data or {}
    if not isinstance(data, dict):
        raise ConfigError(f"{prefix or cls.__name__}: expected a mapping, got {data!r}")
    cls, hints = field_types(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        where = f"{prefix}." if prefix else ""
        raise ConfigError(
            f"unknown config key {where}{unknown[0]} (value {data[unknown[0]]!r}); "
            f"known keys: {', '.join(sorted(fields))}"
        )
    kwargs = {}
    for name, value in data.items():
        kwargs[name] = _convert(hints[name], value, f"{prefix}.{name}" if prefix else name)
    try:
        obj = cls(**kwargs)
    except (ValueError, TypeError) as exc:  # __post_init__ range checks
        raise ConfigError(f"{prefix or cls.__name__}: {exc}") from None
    return obj


def to_dict(obj: Any) -> Any:
    """Dataclass -> plain JSON-able structure (tuples become lists)."""
    if dataclasses.is_dataclass(obj):
        return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, (list, tuple)):
        return [to_dict(v) for v in obj]
    if isinstance(obj, dict):
        return {k: to_dict(v) for k, v in obj.items()}
    return obj


def config_hash(obj: Any) -> str:
    """Stable short hash of a config slice (for manifests and caches)."""
    blob = json.dumps(to_dict(obj), sort_keys=True).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


def deep_merge(base: dict, override: dict | None) -> dict:
    """Recursive dict merge; `override` wins; lists are replaced, not merged."""
    out = dict(base)
    for k, v in (override or {}).items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = deep_merge(out[k], v)
        else:
            out[k] = v
    return out
