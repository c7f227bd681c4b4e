"""Which optional extra provides a module, and the one-line message when it is missing.

The base install (`pip install numerla`) holds what lint, fmt, explain, compile, verify and the
runtime Monitor need. Everything else is an extra of pyproject.toml; this table is the one place
that maps an importable module to the extra that installs it, so that a missing one ends in
"pip install 'numerla[sim]'" rather than an ImportError traceback.
"""

from __future__ import annotations

import importlib.util

# importable top-level module -> the extra of pyproject.toml that installs it
EXTRAS: dict[str, str] = {
    "gymnasium": "sim",
    "highway_env": "sim",
    "pygame": "sim",
    "torch": "rl",
    "stable_baselines3": "rl",
    "matplotlib": "experiment",
    "scipy": "experiment",
    "ray": "experiment",
    "pygls": "lsp",
    "lsprotocol": "lsp",
    "libsumo": "sumo",
    "sumolib": "sumo",
    "traci": "sumo",
    "onnx": "embed",
    "onnxruntime": "embed",
}


def install_hint(extra: str) -> str:
    return f"pip install 'numerla[{extra}]'"


def missing_extra(error: ModuleNotFoundError) -> str | None:
    """The one-line message for an import that failed because an extra is not installed, else None."""
    if "pip install 'numerla[" in str(error):  # raised by `require`: already the message
        return str(error)
    top = (error.name or "").split(".")[0]
    extra = EXTRAS.get(top)
    if extra is None:
        return None
    return f"`{top}` is not installed; it comes with the [{extra}] extra: {install_hint(extra)}"


def require(what: str, *modules: str) -> None:
    """Raise a one-line ModuleNotFoundError naming the extra to install if one of `modules` is missing."""
    for module in modules:
        if importlib.util.find_spec(module) is None:
            extra = EXTRAS[module]
            raise ModuleNotFoundError(f"{what} needs the [{extra}] extra ({module} is not installed): {install_hint(extra)}", name=module)
