"""Compiled numerical step functions.

Pure functions only: no I/O, no logging, no globals, no validation (callers validate at the boundary).
Every kernel is a module-level ``numba.njit(cache=True)`` function, so one compiled copy is cached on disk
and shared by the streaming (per-step) and batch (whole-array) paths.
"""
