"""``python -m saltation_cli`` runs the command-line interface."""

from saltation_cli.cli import main

main()
