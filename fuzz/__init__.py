"""Fuzzing numerla: coverage-guided (atheris, libFuzzer) where atheris is installed, Hypothesis
otherwise; the targets are in `fuzz.targets`, the seed corpus in `fuzz/corpus/TARGET/`.

    python -m fuzz --seconds 30              # every target for 30 s each (what .ci/run does)
    python -m fuzz monitor --seconds 3600    # one target for an hour (the release run, docs/robustness.md)
    python -m fuzz --replay                  # only the corpus (also a pytest test: tests/fuzz)

A finding is saved as `fuzz/findings/TARGET-crash-*` (the input) and the run exits 1; add the
input to `fuzz/corpus/TARGET/` once it is fixed, so that the regression stays tested.
"""
