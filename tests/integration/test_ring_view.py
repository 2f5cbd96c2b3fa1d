"""RingView against a real viser server on a free loopback port, fed by a simulated run."""

from __future__ import annotations

import socket
import time
from collections.abc import Iterator

import httpx
import numpy as np
import pytest
import viser
from websockets.sync.client import connect

from backend.view import RingView
from backend.view import geometry as geo
from backend.view.scene import WORLD_PER_M
from hardware.closed_loop import LoopSettings, Recording, run_closed_loop
from hardware.simulated.objects import ROUND_CONTACT_M
from hardware.simulated.rig import SimulatedRig


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _wait_until(condition, timeout_s: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.01)
    return condition()


@pytest.fixture(scope="module")
def recording() -> Recording:
    return run_closed_loop(SimulatedRig("gelatin-round", seed=2), LoopSettings(duration_s=5))


@pytest.fixture
def view() -> Iterator[RingView]:
    ring = RingView("127.0.0.1", _free_port())
    ring.start()
    yield ring
    ring.close()


def _push(view: RingView, rec: Recording, k: int, t_offset_s: float = 0.0) -> None:
    view.push(
        rec.t_s[k] + t_offset_s,
        rec["ref_m"][k],
        rec["admit_ref_m"][k],
        rec["disp_m"][k],
        rec["force_n"][k],
    )


def test_serves_the_viser_client_and_a_websocket(view: RingView):
    assert view.url == f"http://127.0.0.1:{view.port}"
    page = httpx.get(view.url + "/", timeout=5.0)
    assert page.status_code == 200
    assert "text/html" in page.headers["content-type"] and "<html" in page.text.lower()
    ws_url = f"ws://127.0.0.1:{view.port}"
    with connect(ws_url, subprotocols=[f"viser-v{viser.__version__}"], open_timeout=5) as ws:
        first = ws.recv(timeout=5)  # the scene replay: binary msgpack frames
        assert isinstance(first, bytes) and len(first) > 0


def test_renders_at_least_20_hz_from_a_simulated_run(view: RingView, recording: Recording):
    view.reset_run("gelatin-round", ROUND_CONTACT_M)
    assert view.frames_rendered == 0
    # Feed the run at 100 samples/s for about 1.5 s, wrapping with a growing clock.
    start_frames, k = view.frames_rendered, 0
    t0 = time.monotonic()
    while time.monotonic() - t0 < 1.5:
        _push(view, recording, k % len(recording), (k // len(recording)) * 5.0)
        k += 1
        time.sleep(0.01)
    elapsed_s = time.monotonic() - t0
    rate_hz = (view.frames_rendered - start_frames) / elapsed_s
    assert rate_hz >= 20.0, f"{rate_hz:.1f} frames/s"
    assert view.frames_rendered < k  # frames are paced, not one per push


def test_scene_shows_the_last_pushed_sample(view: RingView, recording: Recording):
    view.reset_run("gelatin-round", [ROUND_CONTACT_M] * 5)
    last = len(recording) - 1
    for k in range(len(recording)):
        _push(view, recording, k)
    assert _wait_until(lambda: view.frames_rendered > 0)
    scene = view._scene  # the handles are the ground truth of what clients receive
    assert scene is not None
    disp = recording["disp_m"][last]
    centres, lengths = geo.bellow_bodies_m(disp)

    def drawn() -> bool:
        return bool(np.allclose(scene.bellows[4].position, centres[4] * WORLD_PER_M, atol=1e-9))

    assert _wait_until(drawn)
    for i in range(5):
        np.testing.assert_allclose(scene.bellows[i].position, centres[i] * WORLD_PER_M, atol=1e-9)
        assert scene.bellows[i].scale[0] == pytest.approx(lengths[i] * WORLD_PER_M)
        ghost_centres, _ = geo.bellow_bodies_m(recording["admit_ref_m"][last])
        np.testing.assert_allclose(scene.ghosts[i].position, ghost_centres[i] * WORLD_PER_M)
        ref_tip = geo.tip_points_m(recording["ref_m"][last])[i] * WORLD_PER_M
        np.testing.assert_allclose(scene.refs[i].position, ref_tip, atol=1e-9)
    assert scene.object.visible
    np.testing.assert_allclose(
        np.linalg.norm(scene.object.vertices, axis=1), 1.125, rtol=1e-5
    )  # 22.5 mm sphere in cm
    assert _wait_until(lambda: scene.surface.visible)
    assert f"{recording.t_s[last]:7.2f} s" in scene.status.text
    # A new run without an object clears the surface and hides the object.
    view.reset_run("none", None)
    assert _wait_until(lambda: not scene.object.visible and not scene.surface.visible)


def test_push_is_cheap_and_never_renders(view: RingView, recording: Recording):
    view.reset_run("none", None)
    before = view.frames_rendered
    for k in range(10_000):
        _push(view, recording, k % len(recording), (k // len(recording)) * 5.0)
    during = view.frames_rendered - before
    assert during < 10_000 // 10
    # The burst is drawn once it is over (a frame follows the last sample).
    assert _wait_until(lambda: view.frames_rendered > before + during)
    with pytest.raises(ValueError, match="disp_m"):
        view.push(0.0, np.zeros(5), np.zeros(5), np.zeros(4), np.zeros(5))


def test_close_is_idempotent_and_frees_the_port():
    port = _free_port()
    ring = RingView("127.0.0.1", port)
    ring.reset_run("balloon", 8.85e-3)  # before start: applied at the first frame
    ring.close()  # before start: nothing to stop
    ring.start()
    assert httpx.get(ring.url, timeout=5.0).status_code == 200
    ring.close()
    ring.close()
    with pytest.raises(httpx.ConnectError):
        httpx.get(f"http://127.0.0.1:{port}/", timeout=2.0)
    with socket.socket() as s:
        # SO_REUSEADDR passes the closed connections' TIME_WAIT, never a live listener.
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.bind(("127.0.0.1", port))
        s.listen()
