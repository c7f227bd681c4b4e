"""The fuzz corpus (fuzz/corpus/TARGET/) replays through its target without a finding, and the
driver runs a bounded Hypothesis session (the engine CI falls back to without atheris)."""

from __future__ import annotations

import pytest

from fuzz.__main__ import CORPUS, NAMES, corpus_files, main
from fuzz.targets import TARGETS


@pytest.mark.parametrize("target", NAMES)
def test_the_corpus_replays_without_a_finding(target: str) -> None:
    files = corpus_files(target)
    assert files, f"fuzz/corpus/{target} is empty"
    for path in files:
        TARGETS[target](path.read_bytes())


def test_the_fmt_target_catches_a_formatter_that_is_not_idempotent(monkeypatch: pytest.MonkeyPatch) -> None:
    import numerla_dsl.formatter as formatter

    import itertools

    real, calls = formatter.format_text, itertools.count()
    monkeypatch.setattr(formatter, "format_text", lambda text, *a, **k: real(text, *a, **k) + f"# pass {next(calls)}\n")
    with pytest.raises(AssertionError, match="idempotent"):
        TARGETS["fmt"]((CORPUS / "fmt" / "example.ssc").read_bytes())


def test_a_bounded_hypothesis_run_is_clean() -> None:
    assert main(["fmt", "--engine", "hypothesis", "--seconds", "2"]) == 0
