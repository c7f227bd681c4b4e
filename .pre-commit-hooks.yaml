# pre-commit (https://pre-commit.com) hooks that a repository of rule files can use:
#
#   repos:
#     - repo: <this repository>
#       rev: <tag>
#       hooks:
#         - id: numerla-lint
#
# `numerla lint` parses, type-checks and runs the Z3 analyses on every staged .ssc file; it exits
# with 1 on errors (or warnings, with `args: [--strict]`), which stops the commit.
- id: numerla-lint
  name: numerla lint (SSC rule files)
  description: Parse, type-check and analyse SSC rule files (coverage, shadowing, empty sets, requirements).
  entry: numerla lint
  language: python
  files: \.ssc$
  require_serial: false
