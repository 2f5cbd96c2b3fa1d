"""A run's life cycle in the server: the manager, the worker's handle and output, the e-stop, the
live stream, alarms, the stored end, replay."""
