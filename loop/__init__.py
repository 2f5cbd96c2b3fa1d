"""The loop that joins controller and rig: a single run (closed_loop), many simulated runs at
once (batch_loop) and the off/on experiment (experiment), paced by hardware.pacing."""
