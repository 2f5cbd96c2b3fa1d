"""The twin's own process: configuration, re-simulation, overlay scores, the identification and
calibration jobs, the pool that runs them (no database, no HTTP)."""
