"""CLI commands ``etnav fleet`` and ``etnav robustness`` (registered on :data:`etnav.cli.app`)."""
