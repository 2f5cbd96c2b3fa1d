"""Service logic between the HTTP routes and the worker: runs, streaming, calibration, compare."""
