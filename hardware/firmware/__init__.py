"""The Arduino firmware (C++: core/, the sketch antrum/, emulator/, hil/) and, in host/, the Python
that builds and launches it on this computer."""
