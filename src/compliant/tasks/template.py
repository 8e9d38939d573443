"""`compliant scenario new --from NAME`: a commented scenario file to start from.

Every key of the schema, in its table, with the value of scenario NAME (its
file's or the default), and above it a comment with what it means, its unit
and what is valid, so the file documents itself. Loading the template gives
NAME's configuration back, apart from `experiment.name` (a new scenario's own
name, so its runs are not reported as the thesis's) and the description.
"""

from __future__ import annotations

import textwrap

from ..config import to_toml
from .experiments import load_config
from .schema import SCHEMA


def _value(v) -> str:
    """The TOML text of one value (`config.to_toml`'s formatting)."""
    return to_toml({"k": v}).split(" = ", 1)[1].strip()


def scenario_template(name: str, new_name: str | None = None) -> str:
    """TOML text of scenario `name` with every key and a comment for each; `new_name` (default my-NAME) its name."""
    cfg = load_config(name)
    cfg["experiment.name"] = new_name or f"my-{name}"
    cfg["experiment.description"] = f"my scenario, started from {name}"
    lines = [
        f"# A scenario started from the built-in {name!r} (`compliant scenario new --from {name}`).",
        "# Run it with `compliant run THIS_FILE.toml`. Every key is optional: a key left out takes the",
        "# schema's default (`compliant config-reference`). Comments: meaning [unit]; valid values.",
    ]
    tables: dict[str, list[str]] = {}  # a TOML table is declared once: its keys together, tables in schema order
    for key in SCHEMA.fields:
        tables.setdefault(key.rpartition(".")[0], []).append(key)
    for sec, keys in tables.items():
        lines += ["", f"[{sec}]"]
        for key in keys:
            lines += _entry(key, cfg[key])
    return "\n".join(lines) + "\n"


def _entry(key: str, value) -> list[str]:
    """The comment lines and the `name = value` line of one key."""
    f = SCHEMA.fields[key]
    short = key.rpartition(".")[2]
    note = f"{f.doc}" + (f" [{f.unit}]" if f.unit else "") + f"; valid: {f.valid_text()}"
    lines = textwrap.wrap(note, 110, initial_indent="# ", subsequent_indent="#   ", break_on_hyphens=False)
    return [*lines, f"{short} = {_value(value)}"]
