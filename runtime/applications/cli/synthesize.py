"""`numerla synthesize RULES`: SSCA on the crosswalk, a new rule file for a person to review.

Drives seeded episodes of a pedestrian behaviour behind RULES (fallback while the mode is novel),
keeps the novel samples, synthesises a guard and an allowed set (SSCAP, lookahead rollouts in
copies of the environment), writes them into the file as formatted source with a provenance comment
on each new rule, runs the full lint on the result, and prints a unified diff.

Nothing is written without `--write`; the write is atomic (a temporary file, then a rename), so a
reader never sees half a file, and it is refused (exit 2, RULES untouched) when RULES changed since
it was read at the start: a lost update otherwise. Exit codes: 0 a verified candidate (written with `--write`), 1 the
candidate was rejected (its diagnostics are printed; nothing is written), 2 usage error, an
unreadable or invalid RULES, or no novel mode seen.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer


def register(app: typer.Typer) -> None:
    @app.command("synthesize")
    def synthesize_command(
        rules: Path = typer.Argument(..., help="The rule file in force (e.g. rules/crosswalk.ssc)."),
        behaviour: str = typer.Option(
            "runner", "--behaviour", help="Pedestrian behaviour to learn from (a registered crosswalk mode)."
        ),
        episodes: int = typer.Option(200, "--episodes", min=1, help="Learning episodes to collect samples in."),
        seed: int = typer.Option(0, "--seed", help="Seed of the episodes and of the rollouts."),
        window: int = typer.Option(3, "--window", min=1, help="W: flagged steps in a row before a mode is novel."),
        surprise: float = typer.Option(
            5.0, "--surprise-threshold",
            help="Also flag a step when the belief's surprise (-log of the best known mode's likelihood) exceeds this; <= 0 turns it off.",
        ),  # fmt: skip
        epsilon: float = typer.Option(0.05, "--epsilon", help="Risk budget: P(collision within K steps) per state."),
        confidence: float = typer.Option(0.95, "--confidence", help="Confidence of the Clopper-Pearson upper bound."),
        horizon: int = typer.Option(30, "--horizon", min=1, help="K: lookahead steps (0.1 s each) of each rollout."),
        rollouts: int = typer.Option(100, "--rollouts", min=1, help="Start states (at most) per candidate set."),
        name: str = typer.Option("ssca_1", "--name", help="Name of the new rule (cells get it as a prefix)."),
        out: Optional[Path] = typer.Option(None, "--out", "-o", help="Where to write (default: RULES itself)."),
        write: bool = typer.Option(False, "--write", help="Write the verified file (atomically); without it, only the diff."),
        json_path: Optional[Path] = typer.Option(None, "--json", help="Also write the synthesis summary as JSON."),
    ) -> None:
        """Synthesise, verify and (with --write) write a rule for a novel pedestrian mode.

        Drives the episodes behind RULES (under the fallback while the mode is novel), synthesises a guard (bounding box, then an LP half-space) and an allowed set per cell of the old rules (SSCAP: lookahead rollouts in copies of the environment, from the samples and from states reached by exploration rollouts, Clopper-Pearson bound <= epsilon, swept over the cells to a fixed point), and runs the full lint (front end, Z3 analyses, every require) on the candidate.

        Prints the unified diff against RULES. Every new rule carries a comment with its samples, estimated risk and confidence. Nothing is written without --write, and the write is atomic. Exit 0 verified, 1 rejected (diagnostics printed, nothing written), 2 usage or input error.
        """
        import sys

        from rich.console import Console

        err = Console(stderr=True, highlight=False, soft_wrap=True)
        if not 0 < confidence < 1:
            err.print(f"error: --confidence must be in (0, 1), got {confidence}", markup=False)
            raise typer.Exit(2)
        if not 0 < epsilon < 1:
            err.print(f"error: --epsilon must be in (0, 1), got {epsilon}", markup=False)
            raise typer.Exit(2)
        if not name.isidentifier():
            err.print(f"error: --name must be an identifier, got {name!r}", markup=False)
            raise typer.Exit(2)

        from numerla_dsl import frontend
        from numerla_dsl.lint import FileResult
        from numerla_dsl.render import render_text

        text, read_diags = frontend.read_source(rules)
        ir = None
        if text is not None:
            ir, read_diags = frontend.check(text, str(rules))
        if text is None or ir is None:
            typer.echo(render_text([FileResult(str(rules), text, read_diags)]), err=True, nl=False)
            raise typer.Exit(2)

        from runtime.scenarios.crosswalk.behaviours import BEHAVIOURS
        from runtime.synthesis.ssca.novel_behaviours import register_novel_behaviours

        register_novel_behaviours()
        if behaviour not in BEHAVIOURS:
            err.print(f"error: unknown behaviour {behaviour!r}; registered: {', '.join(BEHAVIOURS)}", markup=False)
            raise typer.Exit(2)

        import numerla_dsl
        from numerla_dsl.atomic_write import atomic_write_text
        from runtime.embedding.monitor import Monitor
        from runtime.synthesis.ssca.novel_mode_study import learn
        from runtime.synthesis.ssca.pipeline import SSCAConfig

        cfg = SSCAConfig(
            name=name, epsilon=epsilon, delta=1 - confidence, horizon=horizon, rollouts=rollouts, seed=seed
        )
        monitor = Monitor(numerla_dsl.parse(text, str(rules)))
        with err.status(f"driving {episodes} {behaviour} episodes and synthesising ..."):
            try:
                report, detector, phase = learn(
                    monitor, text, str(rules), behaviour, episodes, seed, window=window, config=cfg,
                    surprise_threshold=surprise if surprise > 0 else None,
                )  # fmt: skip
            except ValueError as exc:
                err.print(f"error: {exc}", markup=False)
                raise typer.Exit(2)
        summary = {**report.summary(), "learning_phase": phase.to_dict(), "detections": detector.detections}
        if json_path is not None:
            from numerla_dsl import strict_json

            atomic_write_text(json_path, strict_json.dumps(summary, indent=2) + "\n")

        target = out or rules
        attempt = report.attempts[-1] if report.attempts else None
        if report.candidate is None:
            err.print(f"rejected: no candidate passed verification; {target} is unchanged", markup=False)
            for a in report.attempts:
                for reason in a.verification.reasons:
                    err.print(f"  {reason}", markup=False)
            if attempt is not None and attempt.verification.diagnostics:
                typer.echo(render_text([FileResult(str(target), None, attempt.verification.diagnostics)]), err=True, nl=False)
            raise typer.Exit(1)

        from runtime.synthesis.ssca.adopt import unified_diff

        sys.stdout.write(unified_diff(text, report.candidate.text, str(rules), str(target)))
        cells = summary["cells"]
        err.print(
            f"verified: {len(report.candidate.rules)} new rule(s) from {summary['novel_samples']} novel samples "
            f"({summary['novel_episodes']} episodes); {sum(c['met'] for c in cells)} of {len(cells)} cells met "
            f"epsilon {epsilon} at {confidence:.0%} confidence; {summary['sweeps']} SSCAP sweep(s), "
            f"{'a fixed point' if summary['fixed_point'] else 'no fixed point'}, "
            f"{summary['explored_states']} explored start state(s)",
            markup=False,
        )
        if write:
            # RULES was read minutes ago: refuse to write over an edit made since (a lost update);
            # a separate --out gets the candidate whatever it held
            try:
                atomic_write_text(target, report.candidate.text, expected=text if target.resolve() == rules.resolve() else None)
            except OSError as exc:
                err.print(f"error: {target}: not written: {exc.strerror or exc}", markup=False)
                raise typer.Exit(2)
            err.print(f"wrote {target}", markup=False)
        else:
            err.print(f"not written: pass --write to write {target}", markup=False)
