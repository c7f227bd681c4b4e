"""`python -m fuzz [TARGET ...] [--seconds S] [--replay]`: see the package doc."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
CORPUS = HERE / "corpus"
FINDINGS = HERE / "findings"
NAMES = ("frontend", "fmt", "monitor", "verdict")


def corpus_files(target: str) -> list[Path]:
    return sorted(p for p in (CORPUS / target).glob("*") if p.is_file())


def replay(target: str) -> int:
    """Run every corpus input of `target` once; the number of findings (each printed)."""
    from fuzz.targets import TARGETS

    bad = 0
    for path in corpus_files(target):
        try:
            TARGETS[target](path.read_bytes())
        except Exception as exc:  # a finding: say which input, keep going
            print(f"{target}: {path.name}: {type(exc).__name__}: {exc}", file=sys.stderr)
            bad += 1
    return bad


def grow_seeds(target: str, n: int, seed: int = 0) -> int:
    """Add `n` valid seed inputs to the corpus of a Hypothesis-driven target: random choice
    sequences that Hypothesis accepts (libFuzzer's own first inputs are too short to draw a rule file)."""
    import hashlib
    import random

    from fuzz.targets import TEXT_TARGETS, hypothesis_test
    from fuzz import targets as T

    if target in TEXT_TARGETS:
        raise SystemExit(f"{target} takes rule files; copy .ssc files into {CORPUS / target}")
    test = hypothesis_test(getattr(T, target))
    rng = random.Random(seed)
    (CORPUS / target).mkdir(parents=True, exist_ok=True)
    added = 0
    while added < n:
        used = test.hypothesis.fuzz_one_input(rng.randbytes(4096))
        if used is not None:
            (CORPUS / target / hashlib.sha1(used).hexdigest()[:16]).write_bytes(used)
            added += 1
    return added


def _atheris_available() -> bool:
    try:
        import atheris  # noqa: F401
    except ImportError:
        return False
    return True


def run_atheris(target: str, seconds: float, seed: int = 1) -> int:
    """libFuzzer through atheris in a child process (it ends the process when done): new inputs go
    to a temporary folder, the repository corpus is only read; a crash input goes to findings/.
    With a fixed `-seed`, the inputs tried are a prefix of one fixed sequence (a slower machine
    tries fewer of them), so a run no longer than one already made finds nothing new by chance."""
    FINDINGS.mkdir(exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f"numerla-fuzz-{target}-") as scratch:
        argv = [sys.executable, "-m", "fuzz.atheris_main", target, scratch, str(CORPUS / target),
                f"-max_total_time={int(max(1, seconds))}", "-timeout=60", "-rss_limit_mb=3072",
                f"-max_len={8192 if target in ('frontend', 'fmt') else 4096}",
                f"-artifact_prefix={FINDINGS}/{target}-", "-print_final_stats=1", f"-seed={seed}"]
        return subprocess.run(argv, cwd=HERE.parent).returncode


def run_hypothesis(target: str, seconds: float, seed: int = 1) -> int:
    """Without atheris: Hypothesis generates inputs (byte targets: corpus files, spliced and mutated),
    from `seed` (hypothesis.seed), so that the inputs are a prefix of one fixed sequence as well."""
    from hypothesis import HealthCheck, given, settings
    from hypothesis import seed as hypothesis_seed
    from hypothesis import strategies as st

    from fuzz import targets as T

    seeds = [p.read_bytes() for p in corpus_files(target)] or [b""]
    if target in T.TEXT_TARGETS:
        fn = T.TARGETS[target]

        @settings(deadline=None, database=None, max_examples=50, suppress_health_check=list(HealthCheck))
        @given(st.sampled_from(seeds), st.integers(0, 8192), st.binary(max_size=64), st.integers(0, 64))
        def test(seed: bytes, at: int, insert: bytes, cut: int) -> None:
            at = min(at, len(seed))
            fn(seed[:at] + insert + seed[at + cut:])
    else:
        test = T.hypothesis_test(getattr(T, target), max_examples=20)
    end = time.monotonic() + seconds
    round_ = 0
    while time.monotonic() < end:
        try:
            hypothesis_seed(seed * 1_000_003 + round_)(test)()
            round_ += 1
        except Exception as exc:
            print(f"{target}: finding: {type(exc).__name__}: {exc}", file=sys.stderr)
            return 1
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m fuzz", description=__doc__)
    ap.add_argument("targets", nargs="*", metavar="TARGET", help=f"{', '.join(NAMES)} (default: all)")
    ap.add_argument("--seconds", type=float, default=30.0, help="time per target")
    ap.add_argument("--replay", action="store_true", help="only run the corpus")
    ap.add_argument("--grow-seeds", type=int, metavar="N", help="add N valid seed inputs to each (Hypothesis-driven) target's corpus")
    ap.add_argument("--engine", choices=("auto", "atheris", "hypothesis"), default="auto")
    ap.add_argument("--seed", type=int, default=1, help="the random seed of the run (CI uses the default)")
    args = ap.parse_args(argv)
    names = args.targets or list(NAMES)
    unknown = [n for n in names if n not in NAMES]
    if unknown:
        ap.error(f"unknown target {unknown[0]!r}; choose from {', '.join(NAMES)}")
    os.environ.setdefault("PYTHONHASHSEED", "0")
    if args.grow_seeds:
        for name in names:
            print(f"{name}: {grow_seeds(name, args.grow_seeds)} seed(s) added", file=sys.stderr)
        return 0
    failed = 0
    for name in names:
        found = replay(name)
        print(f"{name}: corpus {len(corpus_files(name))} input(s), {found} finding(s)", file=sys.stderr)
        failed += found
        if args.replay or found:
            continue
        engine = args.engine if args.engine != "auto" else ("atheris" if _atheris_available() else "hypothesis")
        t0 = time.monotonic()
        code = (run_atheris if engine == "atheris" else run_hypothesis)(name, args.seconds, args.seed)
        print(f"{name}: {engine} for {time.monotonic() - t0:.0f} s: {'no finding' if code == 0 else 'FINDING'}", file=sys.stderr)
        failed += code != 0
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
