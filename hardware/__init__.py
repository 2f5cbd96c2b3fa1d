"""Rigs: one `Rig` interface with a simulated body (physics) and a serial body (the Arduino)."""
