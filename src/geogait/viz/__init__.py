"""Figures: the plotting style and the report of an optimisation run."""
