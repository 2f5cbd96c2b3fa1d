"""The twin's own process: configuration, re-simulation, overlay scores, the identification jobs
and the pool that runs them and the calibration jobs (backend.twin.calibration_jobs); no database,
no HTTP."""
