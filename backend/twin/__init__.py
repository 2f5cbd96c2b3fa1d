"""The digital twin: a stored run simulated again on a rig profile, how far the simulation is from
the measurement, the identification of a rig from a run, and the contact model's calibration.

The service side (service, profiles) reads the database and hands the work to the twin's own
process (backend.twin.process, which imports backend.runconfig, backend.process_pool, loop,
hardware and controller only: no database, no FastAPI), away from the server's event loop and
from the worker that owns the rig. Calibration (calibration, calibration_form) reads no database
either: its uploads and fits are jobs that process runs (calibration_jobs).
"""
