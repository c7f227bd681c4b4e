"""`python -m runtime.cli`: the `numerla` command line without the console script."""

from runtime.cli import main

main()
