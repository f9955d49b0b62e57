"""Sim-to-real diagnosis: a log's simulated twin, where the two diverge, which unmodelled effect explains it,
and how far the gap shrinks once that effect is simulated.

This package sits above every other layer (it simulates, maps, and measures), so nothing below imports it.
"""
