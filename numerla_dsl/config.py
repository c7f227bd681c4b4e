"""Project defaults for `numerla lint`, `numerla fmt` and the language server.

Where they come from, like ruff's: the nearest folder, from the starting one (the current folder
for the CLI, the document's folder for the language server) up to the root, that holds a
`numerla.toml` (the whole file is the table) or a `pyproject.toml` with a `[tool.numerla]`
table; within one folder `numerla.toml` wins. Options on the command line override the file.

    [tool.numerla]
    timeout = 10          # solver seconds per file
    strict = false        # warnings fail the lint
    select = ["SSC1"]     # code prefixes to report (default: every code)
    ignore = ["SSC106"]   # code prefixes not to report
    allow-unknown = false # an inconclusive analysis (SSC107) does not fail the lint
    line-width = 100      # where `numerla fmt` wraps

A key the table does not know, or a value of the wrong type, is an error naming the file and the
key (exit 2), never a silent default.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib


class ConfigError(Exception):
    """A configuration file that cannot be used (the message names the file and the key)."""


@dataclass(frozen=True)
class Settings:
    timeout: float = 10.0
    strict: bool = False
    select: tuple[str, ...] = ()  # empty: every code
    ignore: tuple[str, ...] = ()
    allow_unknown: bool = False
    line_width: int = 100
    source: str | None = field(default=None, compare=False)  # the file these came from

    def override(self, **options: Any) -> "Settings":
        """These settings with the options that were given (None: not given) replacing them."""
        return replace(self, **{k: v for k, v in options.items() if v is not None})


# key in the file -> (attribute, accepted type, description for errors)
_KEYS: dict[str, tuple[str, Any, str]] = {
    "timeout": ("timeout", (int, float), "a positive number of seconds"),
    "strict": ("strict", bool, "true or false"),
    "select": ("select", list, "a list of code prefixes, e.g. [\"SSC1\"]"),
    "ignore": ("ignore", list, "a list of code prefixes, e.g. [\"SSC106\"]"),
    "allow-unknown": ("allow_unknown", bool, "true or false"),
    "line-width": ("line_width", int, "an integer of at least 40"),
}


def find_config(start: Path) -> Path | None:
    """The configuration file that applies in `start` (a folder or a file), or None."""
    start = start.resolve()
    folder = start if start.is_dir() else start.parent
    for d in (folder, *folder.parents):
        own = d / "numerla.toml"
        if own.is_file():
            return own
        pyproject = d / "pyproject.toml"
        if pyproject.is_file() and "numerla" in _read(pyproject).get("tool", {}):
            return pyproject
    return None


def _read(path: Path) -> dict[str, Any]:
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as e:
        raise ConfigError(f"{path}: cannot read it: {e}") from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: not valid TOML: {e}") from None


def settings_from(path: Path) -> Settings:
    """The settings in one configuration file (numerla.toml, or pyproject.toml's [tool.numerla])."""
    doc = _read(path)
    table = doc if path.name == "numerla.toml" else doc.get("tool", {}).get("numerla", {})
    where = f"{path}" if path.name == "numerla.toml" else f"[tool.numerla] of {path}"
    if not isinstance(table, dict):
        raise ConfigError(f"{where}: expected a table")
    values: dict[str, Any] = {}
    for key, value in table.items():
        if key not in _KEYS:
            raise ConfigError(f"{where}: unknown key `{key}`; known keys are {', '.join(_KEYS)}")
        attr, kind, expected = _KEYS[key]
        ok = isinstance(value, kind) and not (kind is not bool and isinstance(value, bool))
        if ok and kind is list:
            ok = all(isinstance(v, str) and v.strip() for v in value)
            value = tuple(v.strip().upper() for v in value) if ok else value
        if ok and key == "timeout":
            ok = value > 0
        if ok and key == "line-width":
            ok = value >= 40
        if not ok:
            raise ConfigError(f"{where}: `{key}` must be {expected}, not {value!r}")
        values[attr] = float(value) if key == "timeout" else value
    return Settings(source=str(path), **values)


def load_settings(start: Path | None = None, config: Path | None = None) -> Settings:
    """The settings for a run: from `config` if given, else the file found from `start` (default: cwd)."""
    if config is not None:
        if not config.is_file():
            raise ConfigError(f"{config}: no such configuration file")
        return settings_from(config)
    found = find_config(start or Path.cwd())
    return settings_from(found) if found is not None else Settings()
