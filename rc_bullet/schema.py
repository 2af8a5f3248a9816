"""The config schema machinery: plain data (YAML, JSON, CLI overrides) to frozen dataclasses.

:func:`from_dict` builds a dataclass from a mapping and rejects unknown keys and wrong types
with an error that names the offending key, so a typo never silently falls back to a default.
A class may list keys it no longer has in ``REMOVED`` ({key: the value that is now built in}):
such a key holding that value is accepted and dropped (old run directories and datasets still
load, and mean what they meant), any other value is refused, naming the release that removed
it. The records themselves are in :mod:`rc_bullet.config`.
"""

from __future__ import annotations

import dataclasses
import math
import re
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

import yaml

T = TypeVar("T")

REMOVED_IN = "0.2.0"
_FLOAT = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?")


class ConfigError(ValueError):
    """A configuration value or key is invalid; the message names it."""


def _convert(value: Any, hint: Any, where: str) -> Any:
    origin = typing.get_origin(hint)
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        if isinstance(value, hint):
            return value
        if not isinstance(value, dict):
            raise ConfigError(f"{where}: expected a mapping for {hint.__name__}, got {value!r}")
        return from_dict(hint, value, where)
    if origin is tuple:
        args = typing.get_args(hint)
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where}: expected a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(v, args[0], f"{where}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise ConfigError(f"{where}: expected {len(args)} entries, got {len(value)}")
        pairs = enumerate(zip(value, args, strict=True))
        return tuple(_convert(v, a, f"{where}[{i}]") for i, (v, a) in pairs)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(hint)
        if value is None and type(None) in args:
            return None
        errors = []
        for a in args:
            if a is type(None):
                continue
            try:
                return _convert(value, a, where)
            except ConfigError as e:
                errors.append(str(e))
        raise ConfigError("; ".join(errors))
    if origin is dict:
        if not isinstance(value, dict) or not all(isinstance(k, str) for k in value):
            raise ConfigError(f"{where}: expected a mapping with string keys, got {value!r}")
        return dict(value)
    if origin is typing.Literal:
        if value not in typing.get_args(hint):
            raise ConfigError(f"{where}: {value!r} is not one of {list(typing.get_args(hint))}")
        return value
    if hint is float:
        if isinstance(value, str) and _FLOAT.fullmatch(value.strip()):
            value = float(value)  # YAML 1.1 reads 1e-3 (no dot) as a string
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where}: expected a number, got {value!r}")
        if not math.isfinite(value):
            raise ConfigError(f"{where}: must be finite, got {value!r}")
        return float(value)
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: expected an integer, got {value!r}")
        return value
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true/false, got {value!r}")
        return value
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected a string, got {value!r}")
        return value
    return value


def from_dict(cls: type[T], data: dict[str, Any], where: str | None = None) -> T:
    """Build the dataclass ``cls`` from ``data``; unknown keys and bad types raise ConfigError."""
    where = where or cls.__name__
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: expected a mapping, got {type(data).__name__}")
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls) if f.init}  # type: ignore[arg-type]
    data = _drop_removed(cls, data, where)
    unknown = sorted(set(data) - names)
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {unknown}; valid keys are {sorted(names)}")
    kwargs = {k: _convert(v, hints[k], f"{where}.{k}") for k, v in data.items()}
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as e:
        if isinstance(e, ConfigError):
            raise
        raise ConfigError(f"{where}: {e}") from e


def _drop_removed(cls: type, data: dict[str, Any], where: str) -> dict[str, Any]:
    removed: dict[str, Any] = getattr(cls, "REMOVED", {})
    gone = [k for k in data if k in removed]
    for k in gone:
        if data[k] != removed[k]:
            raise ConfigError(
                f"{where}.{k} was removed in rc_bullet {REMOVED_IN} (CHANGELOG.md, "
                f"{REMOVED_IN}): it loads only at the value now built in, {removed[k]!r}, "
                f"got {data[k]!r}"
            )
    return {k: v for k, v in data.items() if k not in gone} if gone else data


# Field metadata of a key added after data were written: left out of the plain form while it
# holds its default (the behaviour before it existed), so the digests of configs that do not
# use it (scene keys, cache names, dataset keys) stay those of the data already on disk.
LATER = {"later": True}


def to_dict(cfg: Any) -> dict[str, Any]:
    """Plain-data (JSON/YAML-safe) form of a config dataclass; tuples become lists. Fields
    marked :data:`LATER` are left out while they hold their default."""

    def kept(v: Any, f: dataclasses.Field) -> bool:
        return not (f.metadata.get("later") and getattr(v, f.name) == f.default)

    def plain(v: Any) -> Any:
        if dataclasses.is_dataclass(v):
            return {f.name: plain(getattr(v, f.name)) for f in dataclasses.fields(v) if kept(v, f)}
        if isinstance(v, (list, tuple)):
            return [plain(x) for x in v]
        return {k: plain(x) for k, x in v.items()} if isinstance(v, dict) else v

    return plain(cfg)


def load_yaml(cls: type[T], path: str | Path, overrides: dict[str, Any] | None = None) -> T:
    """Defaults <- YAML file <- ``overrides`` (a flat or nested mapping)."""
    merged = _merge(read_yaml_mapping(path), overrides or {})
    return from_dict(cls, merged, where=str(path))


def with_overrides(cfg: T, overrides: dict[str, Any], where: str = "overrides") -> T:
    """``cfg`` with the (flat or nested) keys of ``overrides`` laid over it, checked as a
    config file is (unknown keys and bad types raise ConfigError naming ``where``)."""
    if not isinstance(overrides, dict):
        raise ConfigError(f"{where}: expected a mapping, got {type(overrides).__name__}")
    return from_dict(type(cfg), _merge(to_dict(cfg), overrides), where=where)


def read_yaml_mapping(path: str | Path) -> dict[str, Any]:
    """The top-level mapping of the YAML file at ``path`` (ConfigError if it is not one)."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
    except FileNotFoundError:
        raise ConfigError(f"config file not found: {path}") from None
    except IsADirectoryError:
        raise ConfigError(f"{path}: a directory, not a YAML config file") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a text file (a YAML config is UTF-8 text)") from None
    except OSError as e:
        raise ConfigError(f"{path}: cannot be read ({e.strerror or e})") from None
    except yaml.YAMLError as e:
        raise ConfigError(f"{path}: not valid YAML ({e})") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: the top level must be a mapping")
    return data


def _merge(base: dict[str, Any], extra: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for k, v in extra.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def positive(obj: Any, *names: str) -> None:
    for n in names:
        v = getattr(obj, n)
        vals = v if isinstance(v, tuple) else (v,)
        if any(x <= 0 for x in vals):
            raise ConfigError(f"{type(obj).__name__}.{n} must be positive, got {v}")
