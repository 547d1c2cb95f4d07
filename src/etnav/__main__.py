"""``python -m etnav`` runs the CLI."""

from .cli import main

main()
