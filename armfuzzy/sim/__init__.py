"""Simulation: the loop of stages, its reference and compiled backends, time functions as data,
realism effects, results and their indices."""
