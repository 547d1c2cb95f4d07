"""CLI commands ``etnav tune`` and ``etnav reproduce`` (registered on :data:`etnav.cli.app`)."""
