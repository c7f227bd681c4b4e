# pre-commit (https://pre-commit.com) hooks that a repository of rule files can use:
#
#   repos:
#     - repo: <this repository>
#       rev: <tag>
#       hooks:
#         - id: numerla-lint
#         - id: numerla-fmt
#
# `language: python` installs this package into the hook's own environment with its base
# dependencies only (lark, z3-solver, numpy, pydantic, typer, rich: no torch, gymnasium or
# matplotlib; see the extras in pyproject.toml). `numerla lint` parses, type-checks and runs the
# Z3 analyses on every staged .ssc file and exits with 1 on errors (or warnings, with
# `args: [--strict]`), which stops the commit; `[tool.numerla]` in pyproject.toml or a
# numerla.toml sets its defaults. `numerla fmt --check` stops a commit of a file that is not in
# canonical form (`numerla fmt FILE` rewrites it).
- id: numerla-lint
  name: numerla lint (SSC rule files)
  description: Parse, type-check and analyse SSC rule files (coverage, shadowing, empty sets, requirements).
  entry: numerla lint
  language: python
  files: \.ssc$
  require_serial: false
- id: numerla-fmt
  name: numerla fmt --check (SSC rule files)
  description: Check that SSC rule files are in the canonical form of `numerla fmt`.
  entry: numerla fmt --check
  language: python
  files: \.ssc$
  require_serial: false
