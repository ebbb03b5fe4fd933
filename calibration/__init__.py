"""Bottom layer of rotrack: shared input/output helpers and (later) calibration.

Nothing here imports :mod:`tracker` or :mod:`analysis`.
"""
