"""Figures: each function takes computed results and returns a Matplotlib figure."""
