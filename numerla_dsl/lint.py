"""The lint pipeline: read, front end, then the analyses it is given; one `FileResult` per file.

After the analyses: an inconclusive analysis (SSC107) is an error unless `allow_unknown` (a safety
file must not pass unverified), then `--select` / `--ignore` and `# noqa` (numerla_dsl.suppress).

The analyses are an argument: `LintOptions.analyses`, by default `standard_analyses()` (the Z3
analyses, `numerla_dsl.analysis.run_all`); `()` lints with the front end only. Nothing registers
itself at import time. They run only on files without front-end errors, and only when `--select`
/ `--ignore` leave some analysis code (SSC1xx) to report: `--select SSC0` is the front end alone.
`lint_paths` fans the files out to a process pool when there are analyses to run and several
files, since the solver work is per file and independent.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Callable

from numerla_dsl import deadline
from numerla_dsl.diagnostics import Diagnostic
from numerla_dsl.ir import RulesetIR

if TYPE_CHECKING:
    from numerla_dsl.config import Settings


Analysis = Callable[[RulesetIR, "LintOptions"], list[Diagnostic]]


def standard_analyses() -> tuple[Analysis, ...]:
    """The analyses `numerla lint` runs: every Z3 check, in one solver pass (imports z3)."""
    from numerla_dsl.analysis import run_all

    return (run_all,)


@dataclass
class LintOptions:
    timeout: float = 10.0  # seconds per file: a wall-clock bound on the front end and the analyses
    strict: bool = False  # warnings count as errors
    jobs: int = 0  # worker processes; 0 = one per core when analyses run on several files
    select: tuple[str, ...] = ()  # code prefixes to report (empty: every code)
    ignore: tuple[str, ...] = ()  # code prefixes not to report
    allow_unknown: bool = False  # SSC107 (inconclusive) is a warning instead of an error
    analyses: tuple[Analysis, ...] | None = None  # None: standard_analyses(); (): front end only

    def chosen_analyses(self) -> tuple[Analysis, ...]:
        return standard_analyses() if self.analyses is None else tuple(self.analyses)

    @classmethod
    def from_settings(cls, settings: "Settings") -> "LintOptions":
        return cls(timeout=settings.timeout, strict=settings.strict, select=settings.select,
                   ignore=settings.ignore, allow_unknown=settings.allow_unknown)


SKIPPED_NOTE = "the analyses (SSC101-SSC108) were skipped because of the front-end errors above"


@dataclass
class FileResult:
    path: str
    text: str | None  # None when the file could not be read
    diagnostics: list[Diagnostic] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)  # file-level remarks, e.g. analyses skipped

    @property
    def errors(self) -> int:
        return sum(d.severity == "error" for d in self.diagnostics)

    @property
    def warnings(self) -> int:
        return sum(d.severity == "warning" for d in self.diagnostics)


def _internal(path: str | None, message: str) -> Diagnostic:
    return Diagnostic(code="SSC000", severity="error", message=message, path=path,
                      notes=["please report this with the rule file attached"])


def _timed_out(path: str | None, e: "deadline.DeadlineExceeded", timeout: float) -> Diagnostic:
    from numerla_dsl.codes import CODES

    return Diagnostic(code="SSC107", severity=CODES["SSC107"].severity, path=path,
                      message=f"analysis inconclusive: the time-out of {timeout:g} s ran out in {e.stage}; nothing "
                              "in the file was checked",
                      notes=["raise `--timeout SECONDS`, or split the file"])


def lint_ir(ir: RulesetIR, path: str | None, options: LintOptions) -> list[Diagnostic]:
    out: list[Diagnostic] = []
    for analysis in options.chosen_analyses():
        try:
            found = analysis(ir, options)
        except deadline.DeadlineExceeded as e:  # (the analyses report their own; this is a backstop)
            found = [_timed_out(path, e, options.timeout)]
        except Exception as e:  # an analysis bug is an internal failure (exit 2), not a traceback
            name = getattr(analysis, "__qualname__", repr(analysis))
            found = [_internal(path, f"internal error in the analysis {name}: {type(e).__name__}: {e}")]
        for d in found:
            out.append(d if d.path is not None else d.model_copy(update={"path": path}))
    return out


INCONCLUSIVE = "SSC107"


def analyses_wanted(options: LintOptions) -> bool:
    """Some analysis code (SSC1xx) can be reported under the options' `select` / `ignore`."""
    # Decided without the registry where the options alone tell: it imports every check (the
    # compile targets and `verify` too), which a plain `numerla lint` does not otherwise load.
    if not options.select and not options.ignore:
        return True
    if options.select and not any(p.startswith("SSC1") or "SSC1".startswith(p) for p in options.select):
        return False  # e.g. `--select SSC0`: the front end alone
    from numerla_dsl.codes import ANALYSES
    from numerla_dsl.suppress import selected

    return any(selected(c.code, options.select, options.ignore) for c in ANALYSES)


def lint_text_result(text: str, path: str | None, options: LintOptions | None = None) -> FileResult:
    from numerla_dsl.frontend import check
    from numerla_dsl.suppress import filter_diagnostics

    options = options or LintOptions()
    shown = path or "<text>"
    notes: list[str] = []
    # `--timeout` bounds the whole file, the front end included (`deadline`): a front end cut
    # short is SSC107 for the file, never a pass
    with deadline.bounded(time.monotonic() + max(0.0, float(options.timeout))):
        try:
            ir, diags = check(text, path)
        except deadline.DeadlineExceeded as e:
            ir, diags = None, [_timed_out(path, e, options.timeout)]
        if ir is None:
            if any(d.code not in ("SSC000", INCONCLUSIVE) for d in diags):
                notes.append(SKIPPED_NOTE)
        elif analyses_wanted(options):
            diags = diags + lint_ir(ir, path, options)
    if options.allow_unknown:
        diags = [d.model_copy(update={"severity": "warning"}) if d.code == INCONCLUSIVE else d for d in diags]
    diags = filter_diagnostics(diags, text, ir, path, options.select, options.ignore)
    return FileResult(shown, text, diags, notes)


def lint_text(text: str, path: str | None, options: LintOptions | None = None) -> list[Diagnostic]:
    """Every diagnostic for the rule text: front end, then the analyses. Never raises."""
    return lint_text_result(text, path, options).diagnostics


def lint_file(path: str, options: LintOptions | None = None) -> FileResult:
    from numerla_dsl.frontend import read_source

    text, diags = read_source(path)
    if text is None:
        return FileResult(path, None, diags)
    return lint_text_result(text, path, options)


def expand_paths(paths: list[str]) -> tuple[list[str], list[str]]:
    """Files to lint (a folder means every .ssc under it) and usage errors."""
    files: list[str] = []
    problems: list[str] = []
    for raw in paths:
        p = Path(raw)
        if raw and p.is_dir():  # (`Path("")` is the current folder: the empty path is no file, SSC000)
            found = sorted(str(f) for f in p.rglob("*.ssc") if f.is_file())
            if not found:
                problems.append(f"{raw}: no .ssc files in this folder")
            files.extend(found)
        else:
            files.append(raw)  # a missing or unreadable file becomes an SSC000 diagnostic
    seen: set[str] = set()
    unique = [f for f in files if not (f in seen or seen.add(f))]
    return unique, problems


def lint_paths(paths: list[str], options: LintOptions | None = None) -> list[FileResult]:
    """Lint already-expanded files, in their order; in parallel when the analyses are heavy."""
    options = options or LintOptions()
    jobs = options.jobs or (os.cpu_count() or 1)
    if len(paths) < 2 or jobs < 2 or not options.chosen_analyses():
        return [lint_file(p, options) for p in paths]
    from concurrent.futures import ProcessPoolExecutor  # (here: multiprocessing is 5 ms of a one-file start-up)

    results: list[FileResult] = []
    with ProcessPoolExecutor(max_workers=min(jobs, len(paths))) as pool:
        futures = [pool.submit(lint_file, p, options) for p in paths]
        for path, future in zip(paths, futures):
            try:
                results.append(future.result())
            except Exception as e:  # a crashed worker (e.g. the solver aborted): exit 2, no traceback
                results.append(FileResult(path, None, [_internal(path, f"internal error while linting: {type(e).__name__}: {e}")]))
    return results


def exit_code(results: list[FileResult], strict: bool = False, usage_errors: int = 0) -> int:
    """0 clean (warnings allowed), 1 errors (or warnings with strict), 2 unreadable/internal."""
    if usage_errors or any(d.code == "SSC000" for r in results for d in r.diagnostics):
        return 2
    if any(r.errors for r in results):
        return 1
    if strict and any(r.warnings for r in results):
        return 1
    return 0


def _key(d: Diagnostic) -> tuple[str, str | None]:
    return (d.code, d.rule)


def apply_safe_fixes(result: FileResult, options: LintOptions) -> tuple[FileResult, list[str]]:
    """The file with every safe fix applied that removes its diagnostic and adds no error.

    One fix at a time, each checked by a full re-lint of the result; returns the re-linted result
    (its `text` is the fixed text) and the titles of the fixes applied. Nothing is written here.
    """
    from numerla_dsl.fixes import apply, fixes_for

    if result.text is None:
        return result, []
    current, applied = result, []
    skipped: set[tuple[str, str | None]] = set()
    while True:
        assert current.text is not None
        candidates = [(d, f) for d, f in fixes_for(current.text, current.diagnostics, result.path)
                      if f.safe and _key(d) not in skipped]
        if not candidates:
            return current, applied
        d, fix = candidates[0]
        trial = lint_text_result(apply(current.text, [fix]), result.path, options)
        before = {_key(x) for x in current.diagnostics if x.severity == "error"}
        new_errors = {_key(x) for x in trial.diagnostics if x.severity == "error"} - before
        fewer = sum(_key(x) == _key(d) for x in trial.diagnostics) < sum(_key(x) == _key(d) for x in current.diagnostics)
        if fewer and not new_errors and not any(x.code == "SSC000" for x in trial.diagnostics):
            current, applied = trial, applied + [fix.title]
        else:
            skipped.add(_key(d))
