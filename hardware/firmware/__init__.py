"""The Arduino firmware (C++: core/, the sketch antrum/, emulator/ and hil/ on what both share,
hostrun/) and, in host/, the Python that builds and launches it on this computer."""
