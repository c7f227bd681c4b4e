"""The lazy command registry of `numerla`: complete, in sync with the commands, and light.

`runtime.applications.cli.COMMANDS` lists each command with the line `numerla --help` shows, so that the root
help imports no command module; these tests keep that table true.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from runtime.applications.cli import COMMANDS, _module_commands, app

ROOT = Path(__file__).resolve().parents[4]
HEAVY = ("torch", "gymnasium", "highway_env", "matplotlib", "scipy", "ray", "pygls")


def test_every_registered_command_is_listed_with_its_own_help() -> None:
    for module in sorted({m for m, _ in COMMANDS.values()}):
        for name, command in _module_commands(module).items():
            assert name in COMMANDS, f"{module} registers `{name}`, missing from runtime.applications.cli.COMMANDS"
            assert COMMANDS[name][0] == module
            assert COMMANDS[name][1] == command.get_short_help_str(limit=1000), name


def test_root_help_lists_every_command_and_version_prints() -> None:
    runner = CliRunner()
    r = runner.invoke(app, ["--help"])
    assert r.exit_code == 0
    for name in COMMANDS:
        assert f"  {name} " in r.output
    v = runner.invoke(app, ["--version"])
    assert v.exit_code == 0 and v.output.startswith("numerla ")


def test_unknown_command_is_a_usage_error() -> None:
    r = CliRunner().invoke(app, ["lnit"])
    assert r.exit_code == 2


def _imported_after(argv: list[str], block: str | None = None) -> tuple[int, str, list[str]]:
    """Run `numerla ARGV` in a fresh interpreter; the heavy modules it imported, and its stderr.

    `block`: a module made unimportable (as if its extra were not installed)."""
    code = f"""
import importlib.abc, json, sys
BLOCK = {block!r}
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] == BLOCK:
            raise ModuleNotFoundError(f"No module named {{name!r}}", name=name)
sys.meta_path.insert(0, Block())
sys.argv = ["numerla", *{argv!r}]
from runtime.applications.cli import main
try:
    main()
except SystemExit as e:
    code = e.code
else:
    code = 0
heavy = sorted(m for m in sys.modules if m.split(".")[0] in {HEAVY!r})
print(json.dumps({{"code": code, "heavy": sorted({{m.split(".")[0] for m in heavy}})}}), file=sys.stderr)
"""
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    *lines, last = proc.stderr.strip().splitlines()
    result = json.loads(last)
    return result["code"], "\n".join(lines), result["heavy"]


@pytest.mark.parametrize(
    "argv",
    [
        ["--help"],
        ["--version"],
        ["lint", "rules/crosswalk.ssc"],
        ["fmt", "--check", "rules/crosswalk.ssc"],
        ["explain", "rules/example.ssc", "--mode", "d_car=50", "--mode", "v_car=5", "--mode", "d_ped=-1",
         "--mode", "v_ped=0", "--mode", "light=green"],
        ["compile", "rules/example.ssc"],
    ],
    ids=lambda a: a[0],
)
def test_rule_author_commands_import_no_simulation_or_learning_library(argv: list[str]) -> None:
    code, err, heavy = _imported_after(argv)
    assert code in (0, None), err
    assert heavy == [], f"numerla {' '.join(argv)} imported {heavy}"


def test_a_missing_extra_is_one_line_naming_the_pip_install() -> None:
    code, err, _ = _imported_after(["train", "--steps", "10"], block="torch")
    assert code == 2
    assert err.strip().splitlines() == ["error: numerla train: `torch` is not installed; it comes with the [rl] extra: pip install 'numerla[rl]'"]
    assert "Traceback" not in err
