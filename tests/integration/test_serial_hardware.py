"""Against a real Antrum Arduino: `pytest --rig-port /dev/ttyACM0 -m rig`. Skipped without it."""

from __future__ import annotations

import numpy as np
import pytest

from hardware.serial.rig import SerialRig

pytestmark = pytest.mark.rig


def test_handshake_and_a_short_read(rig_port: str) -> None:
    with SerialRig(rig_port, handshake_timeout_s=5.0) as rig:  # an Uno resets on open: ~2 s
        info = rig.info
        assert info.kind == "serial" and info.n_bellows == 5 and info.firmware_version
        times = []
        for _ in range(20):
            r = rig.read()
            assert r.disp_m.shape == r.force_n.shape == (5,)
            assert np.all(np.isfinite(r.disp_m)) and np.all(r.force_n >= 0)
            times.append(r.t_s)
            rig.command(np.zeros(5))
            rig.advance(0.05)
        assert times[-1] > times[0]
        assert rig.stats.frames_corrupt == 0
