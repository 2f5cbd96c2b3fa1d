"""Identification of a rig: the excitation wave, mechanics and regulator fits, the rig profile they
make."""
