"""CLI command ``etnav simulate``."""
