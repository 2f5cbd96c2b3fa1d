"""Specific rig errors. Each subclasses the builtin it refines and says what to do."""


class RigError(RuntimeError):
    """Base class of every rig fault. The rig has been left vented when one is raised."""


class RigConnectionError(RigError, ConnectionError):
    """The link to the rig is down or never came up (port missing, no HELLO, line silent)."""


class FrameError(RigError, ValueError):
    """A frame could not be decoded (bad CRC, bad COBS, wrong length, wrong protocol version)."""


class SensorFaultError(RigError, ValueError):
    """A reading was not a number (NaN or infinite): a sensor or its line failed. The loop
    vented the rig before raising it; nothing computed from the reading was commanded."""


class SafetyLimitError(RigError):
    """A reading or command crossed a configured safety limit; the rig has been vented."""

    def __init__(self, message: str, *, bellow: int | None = None) -> None:
        super().__init__(message)
        self.bellow = bellow
