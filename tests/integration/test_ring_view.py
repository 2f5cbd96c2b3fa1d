"""RingView against a real viser server on a free loopback port, fed by a simulated run."""

from __future__ import annotations

import socket
import time
from collections.abc import Iterator

import httpx
import numpy as np
import pytest
import viser
from harness import free_port
from websockets.sync.client import connect

from backend.view import RingView
from backend.view import geometry as geo
from backend.view.colormap import MIN_RANGE_N, nice_range, viridis_rgb
from backend.view.scene import IDLE_TEXT, WORLD_PER_M
from hardware.simulated.objects import ROUND_CONTACT_M
from hardware.simulated.rig import SimulatedRig
from loop.closed_loop import LoopSettings, Recording, run_closed_loop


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
    ring = RingView("127.0.0.1", free_port())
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


@pytest.mark.alone  # at least half the render rate over 3 s of wall time
def test_frames_are_bounded_to_the_render_rate(view: RingView, recording: Recording):
    """Pushed at 100 samples/s, the ring is drawn at most render_hz times a second (what keeps
    a software renderer in the browser from starving its page), and at least at half of it."""
    view.reset_run("gelatin-round", ROUND_CONTACT_M)
    assert view.frames_rendered == 0
    start_frames, k = view.frames_rendered, 0
    t0 = time.monotonic()
    while time.monotonic() - t0 < 3.0:
        _push(view, recording, k % len(recording), (k // len(recording)) * 5.0)
        k += 1
        time.sleep(0.01)
    elapsed_s = time.monotonic() - t0
    rate_hz = (view.frames_rendered - start_frames) / elapsed_s
    assert 0.5 * view.render_hz <= rate_hz <= view.render_hz * 1.05 + 1 / elapsed_s, rate_hz
    assert view.frames_rendered < k  # frames are paced, not one per push


def test_scene_shows_the_last_pushed_sample_on_the_runs_colour_range(
    view: RingView, recording: Recording
):
    view.reset_run("gelatin-round", [ROUND_CONTACT_M] * 5)
    last = len(recording) - 1
    for k in range(len(recording)):
        _push(view, recording, k)
    scene = view._scene  # the handles are the ground truth of what clients receive
    assert scene is not None
    disp = recording["disp_m"][last]
    centres, lengths = geo.bellow_bodies_m(disp)

    def drawn() -> bool:
        return bool(np.allclose(scene.bellows[4].position, centres[4] * WORLD_PER_M, atol=1e-9))

    assert _wait_until(drawn)
    peak = float(recording["force_n"].max())
    assert 0.05 < peak < 1.0, peak
    vmax = nice_range(peak)  # its steps are tested on their own (test_view_layout)
    assert _wait_until(lambda: scene.vmax_n == vmax)  # the range follows the run's peak
    assert scene.labels["legend/tick/2"].text == f"{vmax:g}"
    for i in range(5):
        np.testing.assert_allclose(scene.bellows[i].position, centres[i] * WORLD_PER_M, atol=1e-9)
        assert scene.bellows[i].scale[0] == pytest.approx(lengths[i] * WORLD_PER_M)
        colour = viridis_rgb(recording["force_n"][last][i], vmax)
        assert tuple(scene.bellows[i].color) == tuple(int(c) for c in colour)
        ghost_centres, _ = geo.bellow_bodies_m(recording["admit_ref_m"][last])
        np.testing.assert_allclose(scene.ghosts[i].position, ghost_centres[i] * WORLD_PER_M)
        ref_tip = geo.tip_points_m(recording["ref_m"][last])[i] * WORLD_PER_M
        np.testing.assert_allclose(scene.refs[i].position, ref_tip, atol=1e-9)
    assert scene.object.visible and scene.labels["object"].text == "gelatin-round"
    np.testing.assert_allclose(
        np.linalg.norm(scene.object.vertices, axis=1), 1.125, rtol=1e-5
    )  # 22.5 mm sphere in cm
    assert _wait_until(lambda: scene.surface is not None and scene.surface.visible)
    # A new run without an object clears the surface, hides the object, restarts the range.
    view.reset_run("none", None)
    assert _wait_until(lambda: not scene.object.visible and not scene.surface.visible)
    view.push(0.0, np.zeros(5), np.zeros(5), np.zeros(5), np.full(5, 0.01))
    assert _wait_until(lambda: scene.vmax_n == 0.05)


def test_a_fast_runs_batches_fill_the_surface_like_a_real_time_run(recording: Recording):
    """push_history with whole batches (a run 50x faster than real time sends few, long ones)
    keeps one history row per 1/history_hz of run time: the surface has no gaps."""
    ring = RingView("127.0.0.1", 0)
    ring.reset_run("gelatin-round", ROUND_CONTACT_M)
    for start in range(0, len(recording), 200):  # 200-step batches at 18 Hz: 11 s each
        ring.push_history(
            recording.t_s[start : start + 200],
            recording["disp_m"][start : start + 200],
            recording["force_n"][start : start + 200],
        )
    t_rows, _, _ = ring._history.snapshot()
    steps = np.diff(t_rows)
    assert len(t_rows) >= 0.9 * recording.t_s[-1] * ring.layout.history_hz
    assert steps.max() <= 1 / ring.layout.history_hz + 1 / 18.0 + 1e-9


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
    port = free_port()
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


def test_an_ended_run_leaves_the_idle_rig_and_later_pushes_are_ignored(
    view: RingView, recording: Recording
):
    """The view shows the live rig only: after end_run() the rig idle, vented, at rest (no
    object, no surface, the least colour range), and a late batch of the ended run (or a
    re-simulated study point's) does not bring its frames back."""
    scene = view._scene
    assert scene is not None
    rest_centres, _ = geo.bellow_bodies_m(np.zeros(5))
    view.reset_run("gelatin-round", ROUND_CONTACT_M)
    for k in range(len(recording)):
        _push(view, recording, k)
    view.push_history(recording.t_s, recording["disp_m"], recording["force_n"])
    assert _wait_until(lambda: scene.surface is not None and scene.surface.visible)
    assert scene.labels["object"].text == "gelatin-round" and scene.span_s == 5.0
    view.end_run()
    frames = view.frames_rendered
    _push(view, recording, len(recording) - 1)
    view.push_history(recording.t_s, recording["disp_m"], recording["force_n"])

    def idle() -> bool:
        return bool(np.allclose(scene.bellows[0].position, rest_centres[0] * WORLD_PER_M))

    assert _wait_until(idle)
    time.sleep(3 / view.render_hz)  # a late push would be drawn by now
    assert view.frames_rendered == frames and idle()
    assert scene.labels["object"].text == IDLE_TEXT and not scene.object.visible
    assert not scene.surface.visible and scene.vmax_n == MIN_RANGE_N
    low = tuple(int(c) for c in viridis_rgb(0.0, MIN_RANGE_N))
    assert all(tuple(body.color) == low for body in scene.bellows)
    assert len(view._history) == 0
