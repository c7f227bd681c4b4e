"""`import runtime` registers the envs with gymnasium in any import order, without importing it.

`runtime` installs a post-import hook instead of importing gymnasium (the CLI and the base
install must not pay for it); these orders each run in a fresh interpreter.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
ORDERS = {
    "runtime, then gymnasium": "import runtime\nimport gymnasium as gym",
    "gymnasium, then runtime": "import gymnasium as gym\nimport runtime",
    "a find_spec first": "import runtime, importlib.util\nimportlib.util.find_spec('gymnasium')\nimport runtime.scenarios.crosswalk\nimport gymnasium as gym",
    "a registration module first": "import runtime.scenarios.crosswalk.registration\nimport gymnasium as gym",
    "the env module first": "import runtime.scenarios.crosswalk.env\nimport gymnasium as gym",
}


@pytest.mark.parametrize("order", ORDERS.values(), ids=list(ORDERS))
def test_both_envs_are_registered(order: str) -> None:
    code = order + "\nprint('numerla/Crosswalk-v0' in gym.registry, 'numerla/SumoCrosswalk-v0' in gym.registry)"
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.stdout.split() == ["True", "True"], out.stderr


def test_import_runtime_does_not_import_gymnasium() -> None:
    code = "import sys, runtime\nprint('gymnasium' in sys.modules, 'numpy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.stdout.split() == ["False", "False"], out.stderr
