"""The ONNX target: onnxruntime on the generated graph equals decide_batch bit for bit, on 100,000
boundary modes per shipped rule file; a constructed policy with the mask appended masks like
`Ruleset.mask_logits`; constructs the graph cannot express exactly are refused with SSC041."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

import numerla_dsl
from numerla_dsl.target import TargetError
from tests.numerla_dsl.target.boundary_modes import assert_same_as_batch, boundary_modes

try:
    import onnx
    import onnxruntime as ort
except ImportError:  # the [embed] extra is part of the [test] extra: CI has it, so this is a failure
    pytest.fail("onnx / onnxruntime are not installed: pip install -e '.[test]' (or '.[embed]')", pytrace=False)

from numerla_dsl.target.onnx_graph import append_mask, generate  # noqa: E402

ROOT = Path(__file__).resolve().parents[3]
SHIPPED = sorted((ROOT / "rules").rglob("*.ssc"))  # rules/exact/ too


def _key(path: Path) -> str:
    return "_".join(path.relative_to(ROOT / "rules").with_suffix("").parts)


def _run(model, X: np.ndarray) -> dict:
    sess = ort.InferenceSession(model.SerializeToString(), providers=["CPUExecutionProvider"])
    res = dict(zip([o.name for o in sess.get_outputs()], sess.run(None, {"modes": X})))
    masks = {k[len("mask_"):]: v for k, v in res.items() if k.startswith("mask_")}
    intervals = {
        k[len("interval_"):]: {"lo": np.ascontiguousarray(v[:, 0]), "hi": np.ascontiguousarray(v[:, 1]),
                               "lo_open": res[f"interval_open_{k[len('interval_'):]}"][:, 0],
                               "hi_open": res[f"interval_open_{k[len('interval_'):]}"][:, 1]}
        for k, v in res.items() if k.startswith("interval_") and not k.startswith("interval_open_")
    }
    return {"rule": res["rule_index"], "reason": res["reason"], "bad_column": res["bad_column"],
            "out_of_space": res["out_of_space"], "masks": masks, "intervals": intervals}


@pytest.mark.parametrize("path", SHIPPED, ids=_key)
def test_onnxruntime_decides_100k_boundary_modes_bit_for_bit_like_decide_batch(path: Path) -> None:
    rs = numerla_dsl.load(path)
    if any(True for _ in rs.lowered().polys) and path.stem != "highway":
        # grammar v2's products / calls have no exact ONNX form here: refused at the rule, by name
        with pytest.raises(TargetError) as exc:
            generate(rs)
        (d,) = exc.value.diagnostics
        assert d.code == "SSC041" and "cannot express" in d.message and d.rule and d.line > 1
        return
    model = generate(rs)
    X = boundary_modes(rs, 100_000, seed=7)
    assert_same_as_batch(_run(model, X), rs, X, f"ONNX ({path.name})")


def test_a_torch_policy_exported_with_the_mask_appended_masks_like_mask_logits(tmp_path: Path) -> None:
    import torch

    from runtime.learning.cola.policy import load_policy

    rs = numerla_dsl.load(ROOT / "rules" / "crosswalk.ssc")
    policy = load_policy()  # the shipped crosswalk meta-policy: 10 observations -> 7 throttle logits
    path = tmp_path / "policy.onnx"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        torch.onnx.export(policy, (torch.zeros(1, 10),), str(path), input_names=["obs"], output_names=["logits"],
                          dynamic_axes={"obs": {0: "N"}, "logits": {0: "N"}}, dynamo=False)
    fused = append_mask(onnx.load(str(path)), generate(rs), logits="logits", control="throttle")
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(4096, 10)).astype(np.float32)
    X = boundary_modes(rs, 4096, seed=2)
    sess = ort.InferenceSession(fused.SerializeToString(), providers=["CPUExecutionProvider"])
    masked = sess.run(["masked_logits"], {"obs": obs, "ssc/modes": X})[0]
    with torch.no_grad():
        expected = rs.mask_logits(policy(torch.from_numpy(obs)), X, action="throttle").numpy()
    assert np.array_equal(np.isneginf(masked), np.isneginf(expected))
    np.testing.assert_allclose(masked[~np.isneginf(masked)], expected[~np.isneginf(expected)], rtol=1e-5, atol=1e-6)
    assert np.isneginf(masked).any() and (~np.isneginf(masked)).all(axis=1).sum() < len(X)


def test_a_moving_interval_bound_is_refused_with_its_position() -> None:
    text = (
        "ruleset r\nmode { v : real [0, 10] }\naction speed : real [0, 30]\n"
        "rule near:\n  when v < 5\n  allow speed <= v + 2\notherwise allow *\nfallback speed = 0\n"
    )
    rs = numerla_dsl.parse(text, "r.ssc")
    with pytest.raises(TargetError) as exc:
        generate(rs)
    (d,) = exc.value.diagnostics
    assert (d.code, d.line, d.rule) == ("SSC041", 6, "near") and "speed <= v + 2" in d.message


def test_compile_target_onnx_writes_a_model_and_reports_refusals(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from runtime.applications.cli import app

    out = tmp_path / "highway.onnx"
    r = CliRunner().invoke(app, ["compile", str(ROOT / "rules" / "highway.ssc"), "--target", "onnx", "-o", str(out)])
    assert r.exit_code == 0, r.output
    onnx.checker.check_model(onnx.load(str(out)))
    bad = tmp_path / "moving.ssc"
    bad.write_text("ruleset r\nmode { v : real [0, 10] }\naction speed : real [0, 30]\n"
                   "rule near:\n  when v < 5\n  allow speed <= v + 2\notherwise allow *\nfallback speed = 0\n")
    r = CliRunner().invoke(app, ["compile", str(bad), "--target", "onnx", "-o", str(tmp_path / "m.onnx")])
    assert r.exit_code == 1 and "SSC041" in r.output and ":6:" in r.output
    r = CliRunner().invoke(app, ["compile", str(bad), "--target", "c", "-o", str(tmp_path / "c")])
    assert r.exit_code == 1 and "SSC040" in r.output


def test_a_polynomial_atom_is_refused_naming_it_and_its_rule() -> None:
    text = (
        "ruleset r\nmode { v : real [0, 20]  d : real [0, 80] }\naction throttle : {1.0, -1.0}\n"
        "rule far: when d > 50 allow *\nrule stop:\n  when d - 2.9 < v^2 / 16\n  allow throttle == -1.0\n"
        "otherwise allow *\nfallback throttle = -1.0\n"
    )
    with pytest.raises(TargetError) as exc:
        generate(numerla_dsl.parse(text, "r.ssc"))
    (d,) = exc.value.diagnostics
    assert (d.code, d.rule, d.line) == ("SSC041", "stop", 5) and "v" in d.message and "--target c" in d.message


def test_a_forbid_is_refused_not_ignored() -> None:
    text = (
        "ruleset r\nmode { v : real [0, 20] }\naction throttle : {1.0, -1.0}\n"
        "forbid fast: throttle > 0 when v > 10\notherwise allow *\nfallback throttle = -1.0\n"
    )
    with pytest.raises(TargetError) as exc:
        generate(numerla_dsl.parse(text, "r.ssc"))
    (d,) = exc.value.diagnostics
    assert d.code == "SSC041" and "forbid fast" in d.message
