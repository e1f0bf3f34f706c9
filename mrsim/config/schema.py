"""Build frozen dataclasses from plain dicts, rejecting unknown keys with "did you mean".

Supports fields typed ``str``, ``int``, ``float``, ``bool``, ``X | None``, nested dataclasses,
``tuple[Dataclass, ...]`` and ``tuple[str, ...]``. A field's ``metadata`` may carry ``choices``
(allowed values), ``min``/``max`` (inclusive bounds), ``gt`` (exclusive lower bound) and ``doc``.
Errors name the dotted field path, the value and what is allowed.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from typing import Any

from mrsim.errors import ConfigError, allowed_list, did_you_mean


def _origin(tp):
    return typing.get_origin(tp)


def _is_optional(tp) -> tuple[bool, Any]:
    if _origin(tp) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(args) == 1 and len(typing.get_args(tp)) == 2:
            return True, args[0]
    return False, tp


def _check_bounds(value, meta: dict, where: str) -> None:
    if "choices" in meta and value not in meta["choices"]:
        raise ConfigError(
            f"{where}: {value!r} is not allowed{did_you_mean(value, meta['choices'])}; "
            f"allowed: {allowed_list(meta['choices'])}"
        )
    if "gt" in meta and not value > meta["gt"]:
        raise ConfigError(f"{where}: {value!r} must be greater than {meta['gt']}")
    if "min" in meta and value < meta["min"]:
        raise ConfigError(f"{where}: {value!r} must be at least {meta['min']}")
    if "max" in meta and value > meta["max"]:
        raise ConfigError(f"{where}: {value!r} must be at most {meta['max']}")


def _coerce(tp, value, where: str, meta: dict):
    optional, inner = _is_optional(tp)
    if value is None:
        if optional:
            return None
        raise ConfigError(f"{where}: a value is required")
    tp = inner
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise ConfigError(f"{where}: expected a mapping, got {value!r}")
        return build(tp, value, where)
    if _origin(tp) is tuple:
        (elem, _ellipsis) = typing.get_args(tp)
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where}: expected a list, got {value!r}")
        return tuple(_coerce(elem, v, f"{where}[{i}]", {}) for i, v in enumerate(value))
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true or false, got {value!r}")
        out = value
    elif tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                value = int(value)
            else:
                raise ConfigError(f"{where}: expected a whole number, got {value!r}")
        out = value
    elif tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where}: expected a number, got {value!r}")
        out = float(value)
        if out != out or out in (float("inf"), float("-inf")):
            raise ConfigError(f"{where}: expected a finite number, got {value!r}")
    elif tp is str:
        if isinstance(value, bool) or not isinstance(value, (str, int, float)):
            raise ConfigError(f"{where}: expected text, got {value!r}")
        out = str(value)
    else:  # pragma: no cover - schema bug
        raise TypeError(f"unsupported field type {tp!r} at {where}")
    _check_bounds(out, meta, where)
    return out


def build(cls, data: dict, where: str = ""):
    """Instantiate dataclass ``cls`` from ``data``; ``where`` is the dotted path for errors."""
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    for key in data:
        if key not in fields:
            path = f"{where}.{key}" if where else str(key)
            raise ConfigError(
                f"unknown key '{path}'{did_you_mean(key, fields)}; allowed here: {allowed_list(fields)}"
            )
    kwargs = {}
    for name, f in fields.items():
        path = f"{where}.{name}" if where else name
        if name in data:
            kwargs[name] = _coerce(hints[name], data[name], path, dict(f.metadata))
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise ConfigError(f"'{path}' is required")
    obj = cls(**kwargs)
    check = getattr(obj, "validate", None)
    if check is not None:
        check(where)
    return obj


def to_dict(obj, *, for_hash: bool = False) -> Any:
    """Plain, JSON-able dict of a (nested) dataclass.

    ``for_hash`` leaves out fields marked ``hash_omit_default`` while they hold their default:
    fields added to the schema later, so that configurations written before they existed keep
    their hash (and their stored results). A field whose default changed later names the value
    that stays out instead (``hash_omit``: the old default), so old run ids keep their meaning.
    """
    if dataclasses.is_dataclass(obj):
        out = {}
        for f in dataclasses.fields(obj):
            if not f.repr:
                continue
            value = getattr(obj, f.name)
            if for_hash and _hash_omits(f, value):
                continue
            out[f.name] = to_dict(value, for_hash=for_hash)
        return out
    if isinstance(obj, tuple):
        return [to_dict(v, for_hash=for_hash) for v in obj]
    return obj


def _hash_omits(f: dataclasses.Field, value: Any) -> bool:
    if "hash_omit" in f.metadata:
        return value == f.metadata["hash_omit"]
    return bool(f.metadata.get("hash_omit_default")) and value == _default(f)


def _default(f: dataclasses.Field) -> Any:
    if f.default_factory is not dataclasses.MISSING:  # e.g. a nested section
        return f.default_factory()
    return f.default


def field_paths(cls, prefix: str = "") -> list[str]:
    """Every settable dotted path of a dataclass schema (nested dataclasses expanded)."""
    out = []
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        path = f"{prefix}{f.name}"
        _, tp = _is_optional(hints[f.name])
        out.append(path)
        if dataclasses.is_dataclass(tp):
            out.extend(field_paths(tp, path + "."))
    return out


def set_dotted(data: dict, dotted: str, value) -> None:
    """Set ``a.b.c`` in a nested dict, creating mappings as needed (robots[i] via ``robots.0.x``)."""
    parts = dotted.split(".")
    node: Any = data
    for i, part in enumerate(parts[:-1]):
        if isinstance(node, list):
            try:
                node = node[int(part)]
            except (ValueError, IndexError):
                raise ConfigError(f"--set {dotted}: no list item '{part}'") from None
            continue
        nxt = node.get(part)
        if nxt is None:
            nxt = {}
            node[part] = nxt
        if not isinstance(nxt, (dict, list)):
            raise ConfigError(f"--set {dotted}: '{'.'.join(parts[: i + 1])}' is not a mapping")
        node = nxt
    last = parts[-1]
    if isinstance(node, list):
        try:
            node[int(last)] = value
        except (ValueError, IndexError):
            raise ConfigError(f"--set {dotted}: no list item '{last}'") from None
    else:
        node[last] = value
