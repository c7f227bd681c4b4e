"""`python -m runtime.applications.cli`: the `numerla` command line without the console script."""

from runtime.applications.cli import main

main()
