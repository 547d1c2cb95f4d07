"""Sections V-VI and the studies beyond them: sweeps, score, reproduce, tables."""
