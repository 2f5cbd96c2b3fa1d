"""Ctrl-C for a child process, whatever the suite was started from.

A shell starts a background job with SIGINT ignored, and a Python child that inherits the
ignore never installs its KeyboardInterrupt handler: a test that stops a command with SIGINT,
as a terminal would, must give the child the default disposition back."""

from __future__ import annotations

import signal


def default_sigint() -> None:
    """preexec_fn for subprocess.Popen: SIGINT's default disposition in the child."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
