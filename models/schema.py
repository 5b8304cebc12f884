"""YAML model/config files: `kind` + `schema_version`, strict keys, errors that name them.

Every file the project reads goes through `load_document`, and every mapping in it through
`Fields`, so a bad file always fails with the file and the dotted key in the message.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Iterable

import yaml


class SchemaError(ValueError):
    """A model or config file is malformed; the message names the file and the key."""


def load_document(path: str | Path, kind: str | Iterable[str] | None = None) -> dict[str, Any]:
    """Read a YAML mapping with `kind` and integer `schema_version` keys."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as e:
        raise SchemaError(f"{path}: cannot read ({e.strerror or e})") from None
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise SchemaError(f"{path}: not valid YAML ({str(e).splitlines()[0]})") from None
    return check_document(doc, str(path), kind)


def check_document(doc: Any, source: str, kind: str | Iterable[str] | None = None) -> dict[str, Any]:
    if not isinstance(doc, dict):
        raise SchemaError(f"{source}: top level must be a mapping, got {type(doc).__name__}")
    for key in ("kind", "schema_version"):
        if key not in doc:
            raise SchemaError(f"{source}: missing key '{key}'")
    if not isinstance(doc["schema_version"], int) or isinstance(doc["schema_version"], bool):
        raise SchemaError(f"{source}: 'schema_version' must be an integer")
    if kind is not None:
        kinds = (kind,) if isinstance(kind, str) else tuple(kind)
        if doc["kind"] not in kinds:
            raise SchemaError(f"{source}: 'kind' is {doc['kind']!r}, expected one of {list(kinds)}")
    return doc


def dump_document(doc: dict[str, Any], path: str | Path) -> None:
    # UTF-8 as read: notes keep their ± and µ instead of \xB1 escapes
    Path(path).write_text(yaml.safe_dump(doc, sort_keys=False, allow_unicode=True), encoding="utf-8")


class Fields:
    """Typed, strict access to one mapping of a document.

    Use `get_*` for each key, then `done()`: any key not asked for is reported as unknown.
    Errors read "<source>: '<dotted.key>' <problem>".
    """

    def __init__(self, mapping: Any, source: str, prefix: str = ""):
        self._source = source
        self._prefix = prefix
        if not isinstance(mapping, dict):
            raise SchemaError(f"{source}: '{prefix or '<top>'}' must be a mapping, got {type(mapping).__name__}")
        self._m = mapping
        self._seen: set[str] = set()

    def key(self, key: str) -> str:
        return f"{self._prefix}.{key}" if self._prefix else key

    def error(self, key: str, problem: str) -> SchemaError:
        return SchemaError(f"{self._source}: '{self.key(key)}' {problem}")

    def _raw(self, key: str, default: Any) -> Any:
        self._seen.add(key)
        if key not in self._m:
            if default is _REQUIRED:
                raise SchemaError(f"{self._source}: missing key '{self.key(key)}'")
            return default
        return self._m[key]

    def get_float(
        self, key: str, default: Any = None, *, min: float | None = None, max: float | None = None,
        positive: bool = False,
    ) -> float:
        v = self._raw(key, _REQUIRED if default is None else default)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.error(key, f"must be a number, got {v!r}")
        v = float(v)
        if not math.isfinite(v):
            raise self.error(key, f"must be finite, got {v!r}")
        if positive and not v > 0.0:
            raise self.error(key, f"must be > 0, got {v!r}")
        if min is not None and v < min:
            raise self.error(key, f"must be >= {min}, got {v!r}")
        if max is not None and v > max:
            raise self.error(key, f"must be <= {max}, got {v!r}")
        return v

    def get_int(self, key: str, default: Any = None, *, min: int | None = None, max: int | None = None) -> int:
        v = self._raw(key, _REQUIRED if default is None else default)
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.error(key, f"must be an integer, got {v!r}")
        if (min is not None and v < min) or (max is not None and v > max):
            raise self.error(key, f"must be in [{min}, {max}], got {v!r}")
        return v

    def get_str(self, key: str, default: Any = None, *, choices: Iterable[str] | None = None) -> str:
        v = self._raw(key, _REQUIRED if default is None else default)
        if not isinstance(v, str):
            raise self.error(key, f"must be a string, got {v!r}")
        if choices is not None and v not in tuple(choices):
            raise self.error(key, f"must be one of {sorted(choices)}, got {v!r}")
        return v

    def get_bool(self, key: str, default: Any = None) -> bool:
        v = self._raw(key, _REQUIRED if default is None else default)
        if not isinstance(v, bool):
            raise self.error(key, f"must be true or false, got {v!r}")
        return v

    def get_floats(
        self, key: str, length: int | None = None, default: Any = None, *, positive: bool = False
    ) -> tuple[float, ...]:
        v = self._raw(key, _REQUIRED if default is None else default)
        if not isinstance(v, (list, tuple)):
            raise self.error(key, f"must be a list of numbers, got {v!r}")
        if length is not None and len(v) != length:
            raise self.error(key, f"must have {length} numbers, got {len(v)}")
        out = []
        for i, x in enumerate(v):
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(float(x)):
                raise self.error(f"{key}[{i}]", f"must be a finite number, got {x!r}")
            if positive and not float(x) > 0.0:
                raise self.error(f"{key}[{i}]", f"must be > 0, got {x!r}")
            out.append(float(x))
        return tuple(out)

    def get_mapping(self, key: str, default: Any = None) -> "Fields":
        v = self._raw(key, _REQUIRED if default is None else default)
        return Fields(v, self._source, self.key(key))

    def get_any(self, key: str, default: Any = None) -> Any:
        return self._raw(key, _REQUIRED if default is None else default)

    def has(self, key: str) -> bool:
        return key in self._m

    def done(self) -> None:
        unknown = [k for k in self._m if k not in self._seen]
        if unknown:
            raise SchemaError(f"{self._source}: unknown key '{self.key(str(unknown[0]))}'")


_REQUIRED = object()


def open_document(doc: Any, source: str, kind: str, schema_version: int) -> Fields:
    """Check `kind` and `schema_version` of a model/config mapping and return its Fields
    (with both keys already consumed) for reading the rest."""
    check_document(doc, source, kind)
    top = Fields(doc, source)
    top.get_str("kind")
    version = top.get_int("schema_version")
    if version != schema_version:
        raise top.error("schema_version", f"is {version}; this version reads {schema_version}")
    return top
