"""The firmware on this computer: the pty emulator and the simavr hardware-in-the-loop harness,
built and launched."""
