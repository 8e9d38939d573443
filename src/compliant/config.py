"""Typed, validated configuration (design principle 7).

A configuration is a flat mapping of dotted keys (`task.force_n`) to values,
checked against a schema of `Field`s that carry type, unit, default, valid
range and a description. Experiments are TOML files that override defaults;
the CLI's `--set KEY=VALUE` overrides them again. Every error names the key
and what is valid. The user guide's configuration reference is generated from
the schema (`render_reference`), so it cannot drift.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

from .errors import ConfigError

TYPES = ("float", "int", "bool", "str", "vec3", "vec6", "pairs", "rows7")
ROW_WIDTH = {"pairs": 2, "rows7": 7}  # numbers per row of a list-of-rows field
PAIRS_MAX = 100  # pairs of a "pairs" field (a path's via points, a force sequence)


@dataclass(frozen=True)
class Field:
    """One configuration key: type, default, unit, valid range or choices, description."""

    key: str
    type: str
    default: Any
    doc: str
    unit: str = ""
    lo: float | None = None
    hi: float | None = None
    choices: tuple | None = None
    rule: str = ""  # a cross-key rule this key must also meet (checked by the schema's user), shown with the range

    def valid_text(self) -> str:
        if self.choices is not None:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if self.type == "bool":
            return "true or false"
        num = (lambda v: str(int(v))) if self.type == "int" else (lambda v: f"{v:g}")
        lo = "-inf" if self.lo is None else num(self.lo)
        hi = "inf" if self.hi is None else num(self.hi)
        what = {"vec3": "3 numbers, each", "vec6": "6 numbers, each",
                "pairs": f"a list of 1 to {PAIRS_MAX} pairs of numbers [a, b], each number",
                "rows7": f"a list of 1 to {PAIRS_MAX} rows of 7 numbers [t, a, b, c, d, e, f], each number"}.get(self.type, "a number")
        if self.type == "str":
            return "a string"
        kind = "an integer" if self.type == "int" else what
        text = f"{kind} in [{lo}, {hi}]" + (f" {self.unit}" if self.unit else "")
        return f"{text}, and {self.rule}" if self.rule else text

    def check(self, value: Any) -> Any:
        """Return `value` converted to this field's type, or raise ConfigError."""
        bad = ConfigError(f"{self.key} = {value!r} is invalid; valid: {self.valid_text()}")
        t = self.type
        if t == "bool":
            if isinstance(value, bool):
                return value
            if isinstance(value, str) and value.lower() in ("true", "false"):
                return value.lower() == "true"
            raise bad
        if t == "str":
            if not isinstance(value, str):
                raise bad
            if self.choices is not None and value not in self.choices:
                raise bad
            return value
        if t in ROW_WIDTH:
            w = ROW_WIDTH[t]
            if isinstance(value, str):
                try:
                    value = json.loads(value)
                except ValueError:
                    raise bad from None
            try:
                pts = tuple(tuple(float(x) for x in p) for p in value if len(p) == w and not isinstance(p, str))
            except (TypeError, ValueError, KeyError):
                raise bad from None
            if (isinstance(value, str) or len(pts) != len(value) or not 1 <= len(pts) <= PAIRS_MAX
                    or any(isinstance(x, bool) for p in value for x in p)
                    or not all(self._in_range(x) for p in pts for x in p)):
                raise bad
            return pts
        if t in ("vec3", "vec6"):
            n = 3 if t == "vec3" else 6
            if isinstance(value, str):
                value = [v for v in value.replace("[", " ").replace("]", " ").replace(",", " ").split()]
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                value = [value] * n
            try:
                vals = tuple(float(v) for v in value)
            except (TypeError, ValueError):
                raise bad from None
            if len(vals) != n or not all(self._in_range(v) for v in vals):
                raise bad
            return vals
        if isinstance(value, bool):
            raise bad
        try:
            v = int(value) if t == "int" and not (isinstance(value, float) and not value.is_integer()) else float(value)
        except (TypeError, ValueError):
            raise bad from None
        if t == "int":
            if isinstance(value, float) and not value.is_integer():
                raise bad
            v = int(v)
        if not self._in_range(v):
            raise bad
        if self.choices is not None and v not in self.choices:
            raise bad
        return v

    def _in_range(self, v: float) -> bool:
        try:
            if not math.isfinite(v):
                return False
        except OverflowError:  # an int beyond float range: outside any finite range
            return False
        return (self.lo is None or v >= self.lo) and (self.hi is None or v <= self.hi)


class Schema:
    """An ordered set of Fields addressed by dotted key."""

    def __init__(self, fields: Iterable[Field]):
        self.fields: dict[str, Field] = {}
        for f in fields:
            if f.type not in TYPES:
                raise ValueError(f"field {f.key}: type {f.type!r} not in {TYPES}")
            if f.key in self.fields:
                raise ValueError(f"duplicate field {f.key}")
            f.check(f.default)  # defaults must be valid
            self.fields[f.key] = f

    def defaults(self) -> dict[str, Any]:
        return {k: f.default for k, f in self.fields.items()}

    def field(self, key: str) -> Field:
        try:
            return self.fields[key]
        except KeyError:
            section = key.split(".")[0]
            same = [k for k in self.fields if k.split(".")[0] == section]
            hint = f"valid keys in [{section}]: {', '.join(same)}" if same else (
                "valid sections: " + ", ".join(sorted({k.split('.')[0] for k in self.fields}))
            )
            raise ConfigError(f"unknown configuration key {key!r}; {hint}") from None

    def validate(self, values: dict[str, Any]) -> dict[str, Any]:
        out = self.defaults()
        for k, v in values.items():
            out[k] = self.field(k).check(v)
        return out


def flatten(tree: dict, prefix: str = "") -> dict[str, Any]:
    """{'a': {'b': 1}} -> {'a.b': 1}; lists stay values."""
    out = {}
    for k, v in tree.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out


def load_toml(path) -> dict[str, Any]:
    """Read a TOML file into flat dotted keys; ConfigError on unreadable or malformed files."""
    try:
        with open(path, "rb") as fh:
            return flatten(tomllib.load(fh))
    except FileNotFoundError:
        raise ConfigError(f"configuration file {str(path)!r} not found") from None
    except IsADirectoryError:
        raise ConfigError(f"configuration file {str(path)!r} is a directory; valid: a TOML file") from None
    except UnicodeDecodeError as e:
        raise ConfigError(f"configuration file {str(path)!r} is not UTF-8 text (byte {e.start}); valid: a TOML file") from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"configuration file {str(path)!r} is not valid TOML: {e}") from None
    except OSError as e:  # permission denied, a device, ...
        raise ConfigError(f"configuration file {str(path)!r} cannot be read: {e.strerror or e}") from None


def parse_set(items: Iterable[str]) -> dict[str, str]:
    """['a.b=1', ...] -> {'a.b': '1'}; ConfigError on a malformed item or a key given twice."""
    out: dict[str, str] = {}
    given: dict[str, str] = {}
    for item in items:
        if "=" not in item:
            raise ConfigError(f"--set {item!r}: expected KEY=VALUE, e.g. --set task.force_n=20")
        k, v = item.split("=", 1)
        k = k.strip()
        if not k:
            raise ConfigError(f"--set {item!r}: empty key")
        if k in out:  # which one was meant is a guess: refuse rather than let the last win silently
            raise ConfigError(f"--set {k} given twice ({given[k]!r} and {item!r}); valid: each key once")
        out[k], given[k] = v.strip(), item
    return out


def to_toml(values: dict[str, Any]) -> str:
    """Flat dotted keys -> TOML text grouped by section (the exact configuration of a run).

    Top-level keys (no dot, such as a run's `seed`) come first: in TOML a key
    after a `[table]` header belongs to that table. `load_toml(to_toml(v)) == v`
    for values of the schema's types (tuples read back as lists).
    """
    sections: dict[str, list[tuple[str, Any]]] = {"": []}
    for k, v in values.items():
        sec, _, name = k.rpartition(".")
        sections.setdefault(sec, []).append((name, v))

    def fmt(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):  # a JSON string is a TOML basic string (same escapes), but for DEL
            return json.dumps(v, ensure_ascii=False).replace("\x7f", "\\u007f")
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(fmt(x) for x in v) + "]"
        return repr(v)

    lines = []
    for sec, items in sections.items():
        if sec and items:
            lines.append(f"\n[{sec}]")
        lines.extend(f"{name} = {fmt(v)}" for name, v in items)
    return "\n".join(lines).lstrip() + "\n"


def render_reference(schema: Schema, title: str = "Configuration reference", notes: str = "") -> str:
    """Markdown table of every key: unit, default, valid range (and cross-key rule), description."""

    def show(v):
        if isinstance(v, tuple):
            return "[" + ", ".join(show(x) if isinstance(x, tuple) else f"{x:g}" for x in v) + "]"
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, float):
            return f"{v:g}"
        return str(v)

    lines = [f"# {title}", "", "Generated from the schema by `compliant config-reference`; do not edit by hand.", ""]
    if notes:
        lines += [notes, ""]
    current = None
    for k, f in schema.fields.items():
        sec = k.split(".")[0]
        if sec != current:
            lines += ["", f"## [{sec}]", "", "| key | unit | default | valid | meaning |", "|---|---|---|---|---|"]
            current = sec
        lines.append(f"| `{k}` | {f.unit or '-'} | `{show(f.default)}` | {f.valid_text()} | {f.doc} |")
    return "\n".join(lines) + "\n"
