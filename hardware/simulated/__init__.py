"""The simulated rig: the bellows and test objects as physics, one run (SimulatedRig) or many at
once (BatchRig); the actuator and sensor effects are EFFECTS.md."""
