"""Rigs only: one `Rig` interface (rig.py) with a simulated body (simulated/, physics) and a
serial body (serial/, the Arduino and its firmware/), their errors, and the deadline pacer that
a rig or the loop above keeps its clock with (pacing.py)."""
