"""The digital twin: a stored run simulated again on a rig profile, how far the simulation is from
the measurement, and the identification of a rig from a run.

Between the service and the hardware layer: it imports backend.runconfig, hardware and
controller only (no database, no FastAPI), because its work runs in a process of its own
(backend.twin.process.pool), away from the server's event loop and from the worker that owns the
rig.
"""
