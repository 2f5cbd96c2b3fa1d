"""The worker process: owns the rig and runs the fixed-rate control loop of one run at a time."""
