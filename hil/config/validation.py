"""Validation helpers shared by the rig file and the experiment config.

Both are pydantic models with unknown keys rejected, and no float field of either accepts
``.inf`` or ``.nan``. A validation failure becomes one :class:`~hil.errors.ConfigError`, one line
that starts with the first bad key and lists the others as ``path.to.key: what was expected,
got <value>`` (the first :data:`MAX_LISTED_ERRORS` of them, each value cut to :data:`MAX_ECHO_CHARS`).

What is read is bounded, so that a hostile or broken file is refused quickly, by name, instead
of taking minutes or a traceback: a file of at most :data:`MAX_FILE_BYTES`, in UTF-8 (or UTF-16
with its byte-order mark), nested at most :data:`MAX_DEPTH` levels, with at most
:data:`MAX_NODES` values in all; a ``--set`` key path of at most :data:`MAX_KEY_PARTS` parts.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ConfigDict, ValidationError

from hil.errors import ConfigError

__all__ = ["Strict", "load_yaml", "validate", "format_errors", "set_path", "parse_set_item", "check_size",
           "echo", "MAX_FILE_BYTES", "MAX_DEPTH", "MAX_NODES", "MAX_KEY_PARTS", "MAX_LISTED_ERRORS",
           "MAX_ECHO_CHARS"]

M = TypeVar("M", bound=BaseModel)

#: largest config, rig or campaign file read (bytes); longer reference tables go in a CSV file
MAX_FILE_BYTES = 1 << 20
#: deepest nesting of mappings and lists (the schema itself goes five levels deep)
MAX_DEPTH = 32
#: most values (mappings, lists and scalars) in one file or config
MAX_NODES = 50_000
#: most parts of a ``--set`` key path, and its longest text
MAX_KEY_PARTS = 16
MAX_KEY_CHARS = 200
#: bad keys listed in one error message; the others are counted
MAX_LISTED_ERRORS = 10
#: longest text of a value echoed in an error message
MAX_ECHO_CHARS = 80


#: the C parser when PyYAML has it (fast on large files), else the pure-Python one; both safe
_Loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class Strict(BaseModel):
    """Base of every config section: unknown keys are errors, values are validated on assignment,
    and no float is infinite or NaN (a rate, a duration or a gain that is not a number)."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True, frozen=False, allow_inf_nan=False)


def echo(value: Any, limit: int = MAX_ECHO_CHARS) -> str:
    """``repr(value)`` cut to ``limit`` characters, for error messages (never the whole of a
    million-element list)."""
    if isinstance(value, (dict, list, tuple)) and len(value) > limit:
        return f"<{type(value).__name__} of {len(value)} items>"
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 15] + f"... ({len(text)} chars)"


def load_yaml(path: str | Path) -> dict:
    """Read a YAML mapping; any reason it cannot be read is one ConfigError naming the file: not
    there, too large, not text, a syntax error, too deep or too big, a non-mapping top level."""
    p = Path(path)
    try:
        with p.open("rb") as f:
            raw = f.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise ConfigError(f"cannot read file: {exc.strerror or exc}", source=str(p)) from None
    except ValueError as exc:  # a name the OS cannot take (a NUL character)
        raise ConfigError(f"cannot read file: {exc}", source=echo(str(p))) from None
    if len(raw) > MAX_FILE_BYTES:
        raise ConfigError(f"file is larger than {MAX_FILE_BYTES >> 20} MiB: not a config "
                          f"(long reference tables go in a CSV file, reference.path)", source=str(p))
    try:
        # bytes, not text: PyYAML reads the byte-order mark (UTF-8, UTF-16 LE/BE) itself
        data = yaml.load(raw, Loader=_Loader)
    except yaml.reader.ReaderError as exc:
        raise ConfigError(f"not a UTF-8 or UTF-16 text file: {exc.reason} at byte {exc.position}",
                          source=str(p)) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError(f"invalid YAML{where}: {problem}", source=str(p)) from None
    except RecursionError:
        raise ConfigError(f"nested more than {MAX_DEPTH} levels deep", source=str(p)) from None
    except ValueError as exc:  # PyYAML takes "0b_" for a binary integer, then cannot convert it
        raise ConfigError(f"invalid YAML: a value that looks like a number and is not one ({exc})",
                          source=str(p)) from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"top level must be a mapping, got {type(data).__name__}", source=str(p))
    check_size(data, source=str(p))
    return data



def check_size(data: Any, *, source: str | None = None, path: str = "") -> None:
    """Refuse ``data`` nested deeper than :data:`MAX_DEPTH` or holding more than :data:`MAX_NODES`
    values. Iterative (no recursion) and stops at the first excess, so YAML aliases that repeat a
    subtree exponentially are refused as soon as they pass the limit."""
    stack: list[tuple[Any, int, str]] = [(data, 0, path)]
    nodes = 0
    while stack:
        obj, depth, where = stack.pop()
        nodes += 1
        if nodes > MAX_NODES:
            raise ConfigError(f"more than {MAX_NODES} values: not a config (long reference tables go in a "
                              f"CSV file, reference.path)", path=path, source=source)
        if depth > MAX_DEPTH:
            raise ConfigError(f"nested more than {MAX_DEPTH} levels deep", path=_cut(where), source=source)
        if isinstance(obj, dict):
            stack.extend((v, depth + 1, f"{where}.{k}" if where else str(k)) for k, v in obj.items())
        elif isinstance(obj, (list, tuple)):
            stack.extend((v, depth + 1, where) for v in obj)


def _cut(key: str) -> str:
    return key if len(key) <= MAX_KEY_CHARS else key[:MAX_KEY_CHARS] + "..."


def _allowed_keys(model: type[BaseModel], loc: tuple) -> list[str]:
    """Field names allowed at ``loc`` (best effort, for 'unknown key' messages)."""
    cur: Any = model
    for part in loc[:-1]:
        if isinstance(part, int):
            continue
        fields = getattr(cur, "model_fields", None)
        if not fields or part not in fields:
            return []
        ann = fields[part].annotation
        cur = _first_model(ann)
        if cur is None:
            return []
    fields = getattr(cur, "model_fields", None)
    return sorted(fields) if fields else []


def _first_model(ann: Any) -> type[BaseModel] | None:
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return ann
    for arg in getattr(ann, "__args__", ()) or ():
        found = _first_model(arg)
        if found is not None:
            return found
    return None


def format_errors(model: type[BaseModel], exc: ValidationError, prefix: str = "") -> list[tuple[str, str]]:
    """(path, message) pairs for every error of ``exc``."""
    out = []
    for err in exc.errors():
        loc = tuple(p for p in err["loc"] if not (isinstance(p, str) and p.startswith("function-")))
        # pydantic puts the tag of a discriminated/union member into loc; keep only real keys
        path = ".".join(str(p) for p in loc)
        if prefix:
            path = f"{prefix}.{path}" if path else prefix
        kind = err["type"]
        if kind == "extra_forbidden":
            allowed = _allowed_keys(model, loc)
            msg = "unknown key" + (f"; allowed keys: {', '.join(allowed)}" if allowed else "")
        elif kind == "missing":
            msg = "required key is missing"
        else:
            msg = err["msg"]
            if msg.startswith("Value error, "):
                msg = msg[len("Value error, "):]
            msg = msg[0].lower() + msg[1:] if msg else msg
            if "input" in err and kind not in ("model_type", "dict_type"):
                msg += f", got {echo(err['input'])}"
        out.append((_cut(path), msg))
    return out


def validate(model: type[M], data: Any, source: str | None = None, prefix: str = "") -> M:
    """Validate ``data`` against ``model``; raise one ConfigError naming every bad key."""
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        errs = format_errors(model, exc, prefix)
        first_path = errs[0][0] if errs else ""
        if len(errs) == 1:
            raise ConfigError(errs[0][1], path=first_path, source=source) from None
        # one line, the first key first (as ConfigError prints it), then the others
        others = "; ".join(f"{p}: {m}" for p, m in errs[1:MAX_LISTED_ERRORS])
        more = f"; and {len(errs) - MAX_LISTED_ERRORS} more" if len(errs) > MAX_LISTED_ERRORS else ""
        raise ConfigError(f"{errs[0][1]} (and {len(errs) - 1} more error{'s' if len(errs) > 2 else ''}: "
                          f"{others}{more})", path=first_path, source=source) from None


def parse_set_item(item: str) -> tuple[str, Any]:
    """Parse ``key.path=value`` from ``--set``; the value is read as YAML (numbers, lists, null)."""
    if "=" not in item:
        raise ConfigError(f"--set expects key.path=value, got {echo(item)}")
    key, _, raw = item.partition("=")
    key = key.strip()
    if not key or any(not part for part in key.split(".")):
        raise ConfigError(f"--set: bad key path {echo(key)}")
    if len(key) > MAX_KEY_CHARS or key.count(".") >= MAX_KEY_PARTS:
        raise ConfigError(f"--set: a key path has at most {MAX_KEY_PARTS} parts and {MAX_KEY_CHARS} characters, "
                          f"got {key.count('.') + 1} parts, {len(key)} characters: {echo(key)}")
    try:
        value = yaml.load(raw, Loader=_Loader) if raw.strip() else None
    except (yaml.YAMLError, ValueError):  # ValueError: PyYAML takes "0b_" for a binary int, then fails on it
        value = raw
    except RecursionError:
        raise ConfigError(f"--set {_cut(key)}: the value is nested more than {MAX_DEPTH} levels deep") from None
    check_size(value, path=_cut(key))
    return key, value


def set_path(data: dict, key: str, value: Any) -> None:
    """Set ``data[a][b][c] = value`` for ``key = 'a.b.c'``, creating mappings on the way."""
    parts = key.split(".")
    cur = data
    for i, part in enumerate(parts[:-1]):
        nxt = cur.get(part)
        if nxt is None:
            nxt = cur[part] = {}
        elif not isinstance(nxt, dict):
            raise ConfigError(
                f"cannot set {_cut(key)!r}: {'.'.join(parts[: i + 1])} is a {type(nxt).__name__}, not a mapping"
            )
        cur = nxt
    cur[parts[-1]] = value
