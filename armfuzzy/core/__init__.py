"""Foundations every layer may use: the error taxonomy, argument checks, atomic file writes, lazy
numba."""
