"""Figures, Meshcat pages and the thesis reproduction."""
