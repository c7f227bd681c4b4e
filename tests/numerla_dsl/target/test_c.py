"""The C target decides exactly like the Python compiled function, bit for bit.

Differential: each shipped rule file is compiled to C, built with gcc (and clang where present)
under -std=c99 -Wall -Wextra -Werror -pedantic, and run through ctypes on a million modes biased to
thresholds, ulp neighbours, near-ties, NaN and out-of-range values; hypothesis draws random rule
files too. Without gcc the tests fail (they say how to install it): CI has gcc.
"""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
import subprocess
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

import numerla_dsl
from numerla_dsl.compiled import Ruleset
from numerla_dsl.target import TargetError
from numerla_dsl.target.c import generate, hexf
from numerla_dsl.target.c_build import CLibrary, build, compilers
from tests.numerla_dsl.target.boundary_modes import (
    assert_batch_agrees_with_decide,
    assert_same_as_batch,
    boundary_modes,
)
from tests.strategies import as_vector, modes, rulesets

ROOT = Path(__file__).resolve().parents[3]
SHIPPED = sorted((ROOT / "rules").rglob("*.ssc"))  # rules/exact/ too


def _key(path: Path) -> str:
    return "_".join(path.relative_to(ROOT / "rules").with_suffix("").parts)
N_MODES = 1_000_000


def _gcc() -> str:
    if shutil.which("gcc") is None:
        pytest.fail("gcc is not installed: the C target's differential tests need it (apt-get install gcc)")
    return "gcc"


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[Ruleset, CLibrary]]:
    _gcc()
    folder = tmp_path_factory.mktemp("c")
    out = {}
    for path in SHIPPED:
        rs = numerla_dsl.load(path)
        src = generate(rs, prefix=_key(path))
        out[_key(path)] = (rs, CLibrary(build(src, folder, "gcc"), src))
    return out


@pytest.mark.parametrize("path", SHIPPED, ids=_key)
def test_a_million_boundary_modes_decide_bit_for_bit_like_decide_batch(built, path: Path) -> None:
    rs, lib = built[_key(path)]
    X = boundary_modes(rs, N_MODES, seed=len(path.stem))
    b = rs.decide_batch(X)
    assert_same_as_batch(lib.decide_batch(X), rs, X, f"C ({path.name})", b)
    # the reference itself: decide_batch agrees with decide (on a sample; decide is the slow one)
    assert_batch_agrees_with_decide(rs, X, b, sample=20_000)


@pytest.mark.parametrize("cc", ["gcc", "clang"])
def test_every_shipped_file_compiles_cleanly_under_strict_flags(cc: str, tmp_path: Path) -> None:
    if cc == "gcc":
        _gcc()
    elif cc not in compilers():
        pytest.skip("clang is not installed (only gcc is required)")
    for path in SHIPPED:
        rs = numerla_dsl.load(path)
        src = generate(rs, prefix=_key(path))
        lib = CLibrary(build(src, tmp_path, cc, opt="-O1"), src)
        X = boundary_modes(rs, 20_000, seed=1)
        assert_same_as_batch(lib.decide_batch(X), rs, X, f"{cc} ({path.name})")


def test_the_struct_entry_point_and_the_enum_constants(tmp_path: Path) -> None:
    """`<prefix>_decide` takes a struct with members as C constants; an unknown member falls back."""
    _gcc()
    rs = numerla_dsl.load(ROOT / "rules" / "crosswalk.ssc")
    src = generate(rs)
    build(src, tmp_path)
    main = tmp_path / "main.c"
    main.write_text(
        '#include <stdio.h>\n#include "crosswalk.h"\n'
        "int main(void) {\n"
        "    crosswalk_mode m = {40.0, 5.0, -1.0, -1.0, CROSSWALK_LIGHT_UNSEEN};\n"
        "    crosswalk_decision d;\n"
        "    crosswalk_decide(&m, &d);\n"
        '    printf("%d %s %d\\n", (int)d.rule, d.rule >= 0 ? crosswalk_rule_names[d.rule] : "-", (int)d.masks.throttle[1]);\n'
        "    m.light = 7;\n"
        "    crosswalk_decide(&m, &d);\n"
        '    printf("%d %s %d %d\\n", (int)d.rule, crosswalk_reason_name(d.reason), (int)d.bad_column, (int)d.masks.throttle[4]);\n'
        "    return 0;\n}\n"
    )
    exe = tmp_path / "main"
    subprocess.run(["gcc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", str(main), str(tmp_path / "crosswalk.c"), "-o", str(exe)], check=True)
    lines = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.splitlines()
    expected = rs.decide({"d_car": 40.0, "v_car": 5.0, "d_ped": -1.0, "v_ped": -1.0, "light": "unseen"})
    assert lines[0] == f"{expected.index} {expected.rule} {int(expected.masks['throttle'][1])}"
    assert lines[1] == "-2 unknown_member 4 1"  # the fallback: throttle -1.0 is choice 4


SETTINGS = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


@SETTINGS
@given(st.data(), st.booleans())
def test_random_rule_files_compile_to_c_that_decides_like_decide_batch(data: st.DataObject, v2: bool) -> None:
    """Random rule files, half of them with grammar v2's products, powers and min/max/abs."""
    _gcc()
    gen = data.draw(rulesets(v2=v2))
    rs = Ruleset.from_ir(gen.ir)
    try:
        src = generate(rs, prefix="r")
    except TargetError as exc:  # a construct the C target refuses: it says which, with a position
        (d,) = exc.diagnostics
        assert d.code == "SSC040" and ("moves with the mode" in d.message or "forbid" in d.message)
        event("refused: a moving interval bound")
        return
    event("compiled")
    with tempfile.TemporaryDirectory() as folder:
        lib = CLibrary(build(src, folder, opt="-O0"), src)
    drawn = [as_vector(gen.ir, m) for m in data.draw(st.lists(modes(gen), min_size=20, max_size=60))]
    X = np.array([v for v in drawn if v is not None] or [[0.0] * len(gen.ir.mode)], dtype=float)
    X = np.concatenate([X, boundary_modes(rs, 3000, seed=data.draw(st.integers(0, 2**16)))])
    assert_same_as_batch(lib.decide_batch(X), rs, X, "C (random rule file)")


def test_hex_constants_are_exact() -> None:
    for f in (0.1, -2.5, 5e-324, 1.7976931348623157e308, 0.0, -0.0):
        assert float.fromhex(hexf(f).strip("()")) == f and str(hexf(f)).startswith("(") == (str(f)[0] == "-")


def test_the_c_example_builds_with_make_and_decides_its_csv_like_python(tmp_path: Path) -> None:
    _gcc()
    if shutil.which("make") is None:
        pytest.fail("make is not installed: the C example needs it (apt-get install make)")
    example = tmp_path / "c"
    shutil.copytree(ROOT / "examples" / "c", example, ignore=shutil.ignore_patterns("build"))
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    numerla = shutil.which("numerla") or f"{sys.executable} -c 'from runtime.applications.cli import main; main()'"
    proc = subprocess.run(["make", "-C", str(example), f"RULES={ROOT / 'rules' / 'crosswalk.ssc'}", f"NUMERLA={numerla}"],
                          capture_output=True, text=True, env=env)
    assert proc.returncode == 0, proc.stderr
    out = [line for line in proc.stdout.splitlines() if line.count(",") == 2][1:]
    rs = numerla_dsl.load(ROOT / "rules" / "crosswalk.ssc")
    rows = (example / "modes.csv").read_text().splitlines()[1:]
    assert len(out) == len(rows) >= 5
    for line, row in zip(out, rows):
        *reals, light = row.split(",")
        d = rs.decide({**dict(zip(["d_car", "v_car", "d_ped", "v_ped"], map(float, reals))), "light": light})
        values = [float(v) for v, ok in zip(rs.ir.control("throttle").choices, d.masks["throttle"]) if ok]
        rule, reason, allowed = line.split(",")
        assert rule == (d.rule or d.source) and reason == (d.reason_code or "")
        assert [float(v) for v in allowed.split("|")] == values


POLY_RULES = """
ruleset poly
mode {
  v : real [0, 20]
  d : real [-5, 80]
  w : real [-3, 3]
  light : {red, green}
}
action throttle : {1.0, 0.0, -1.0}
rule stop: when d - 2.9 < v^2 / 16 and light == red allow throttle == -1.0
rule wide: when abs(w) * v >= 1.5 and min(d, 3 * v) > 10 allow throttle <= 0
rule box: when max(v * w, d / 3) < 2.25 allow throttle in {0.0, -1.0}
otherwise allow *
fallback throttle = -1.0
"""


def test_polynomial_and_min_max_abs_atoms_decide_exactly_in_c(tmp_path: Path) -> None:
    """(v2) Products, powers and calls: float with the proven bound, exact integers in the band;
    exact ties placed on purpose (v^2 / 16 = d - 2.9 on dyadic values, |w| v = 1.5, v w = 2.25)."""
    _gcc()
    rs = numerla_dsl.parse(POLY_RULES)
    src = generate(rs)
    lib = CLibrary(build(src, tmp_path), src)
    rng = np.random.default_rng(0)
    X = boundary_modes(rs, 300_000, seed=5)
    n = 60_000
    v = rng.integers(0, 81, n) / 4.0  # quarters: v^2 / 16 is exact
    ties = np.stack([v, v * v / 16 + 2.9, np.where(v > 0, 1.5 / np.maximum(v, 0.25), 0.0), rng.integers(0, 2, n)], axis=1)
    ties[: n // 2, 2] = np.where(v[: n // 2] > 0, 2.25 / np.maximum(v[: n // 2], 0.25), 0.0)
    ties[:, 1] = np.where(rng.random(n) < 0.5, np.nextafter(ties[:, 1], rng.choice([-np.inf, np.inf], n)), ties[:, 1])
    X = np.concatenate([X, ties])
    assert_same_as_batch(lib.decide_batch(X), rs, X, "C (polynomial atoms)")
