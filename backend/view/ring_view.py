"""RingView: the live 3D view of the ring, served by viser on its own port.

Producers (the service's sample stream) call push() with the latest sample and push_history()
with every sample of a batch, at any rate; both only store, under a lock: never rendering. A
daemon render thread draws at most render_hz frames a second (only when a new sample came),
the space-time surface at most surface_hz times a second (only when the history grew), each
inside `server.atomic()`. So the view never runs in, or slows, the control loop, a burst of
pushes costs one frame, and the browser draws a bounded number of frames: each update makes
viser's client render for a short while, so the update rate is the client's frame budget,
which in software rendering (no GPU) is what keeps the page around the view responsive.

The force colour range follows the run: its top is nice_range() of the largest force pushed
since the run began; when it moves up a step the legend and the surface are redrawn.

The view shows the live rig only: from reset_run() (a run starts) to end_run() (it ended, the
rig is vented) it draws the pushed samples; outside a run it shows the rig idle, vented, at
rest, and ignores pushes (a late batch of an ended run, a study point's re-simulation).
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass

import numpy as np
import viser
from numpy.typing import ArrayLike
from viser._messages import RemoveNotificationMessage

from backend.view import access
from backend.view.access import ViewAccess
from backend.view.colormap import MIN_RANGE_N, nice_range
from backend.view.geometry import N_BELLOWS
from backend.view.scene import Frame, RingScene
from backend.view.spacetime import SampleHistory, SurfaceLayout

log = logging.getLogger(__name__)
#: Frames a second of the ring, and updates a second of the surface: what a software renderer
#: draws without starving the page (measured in tests/e2e/test_e2e_view.py).
RENDER_HZ = 2.0
SURFACE_HZ = 0.5


@dataclass(frozen=True)
class _PendingRun:
    object_name: str
    contact_m: list[float] | float | None


#: The id of the notice viser's client shows over the scene's top-left corner, until closed,
#: when WebGL renders in software (viser/client/src/BrowserWarning.tsx, viser 1.1).
SOFTWARE_NOTICE_ID = "webgl-software-rendering"


def _dismiss_software_notice(client: viser.ClientHandle) -> None:
    """Hide the client's "Software WebGL rendering detected" notice: the dashboard already says
    so (the Show toggle's title) and the view limits its own frame rate for it, while the notice
    would cover the colour bar. viser has no option or query parameter for it; its client hides
    any notification by id on a RemoveNotificationMessage, which is what a notification handle's
    remove() sends (a no-op when the client shows no such notice, e.g. on a GPU)."""
    client._websock_connection.queue_message(RemoveNotificationMessage(SOFTWARE_NOTICE_ID))


def _five(name: str, value: ArrayLike) -> np.ndarray:
    array = np.array(value, dtype=float).reshape(-1)
    if array.shape != (N_BELLOWS,):
        raise ValueError(f"{name}: expected {N_BELLOWS} values, found shape {array.shape}")
    return array


class RingView:
    """The viser view of the five bellows, the object, the reference and the space-time surface.

    render_hz / surface_hz bound the frame rates (Hz); layout places and samples the surface.
    """

    def __init__(
        self,
        host: str,
        port: int,
        *,
        render_hz: float = RENDER_HZ,
        surface_hz: float = SURFACE_HZ,
        layout: SurfaceLayout | None = None,
        page_port: int | None = None,
        allowed_hosts: tuple[str, ...] = (),
    ) -> None:
        """page_port: the dashboard's port; given, the view answers only the Host names and
        page origins the API does (backend.view.access), its own port's and page_port's."""
        for name, value in (("render_hz", render_hz), ("surface_hz", surface_hz)):
            if not value > 0:
                raise ValueError(f"{name} must be > 0, got {value}")
        self.host = host
        self.port = port
        self.render_hz = render_hz
        self.surface_hz = surface_hz
        self.layout = layout or SurfaceLayout()
        self._lock = threading.Lock()
        self._latest: Frame | None = None
        self._sample_count = 0
        self._peak_n = 0.0
        self._history = SampleHistory(self.layout.n_rows, 1.0 / self.layout.history_hz)
        self._pending_run: _PendingRun | None = None
        self._live = False
        self._pending_idle = False
        self._clear_surface = False
        self._frames = 0
        self._surfaces = 0
        self._stop = threading.Event()
        self._server: viser.ViserServer | None = None
        self._scene: RingScene | None = None
        self._thread: threading.Thread | None = None
        self._access = (
            None
            if page_port is None
            else ViewAccess.of(host, allowed_hosts, lambda: {self.port, page_port})
        )

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}"

    @property
    def frames_rendered(self) -> int:
        """Frames of the ring drawn so far (only when a new sample arrived)."""
        return self._frames

    @property
    def surfaces_rendered(self) -> int:
        """Updates of the space-time surface sent so far."""
        return self._surfaces

    def start(self) -> None:
        """Start the viser server, build the scene once and the render thread."""
        if self._server is not None:
            raise RuntimeError("RingView already started; close() it first")
        self._stop.clear()
        access.install()
        access.set_policy(self._access)
        server = viser.ViserServer(host=self.host, port=self.port, verbose=False)
        self._server = server
        # viser moves to the next free port when the requested one is taken (and port 0 asks the
        # OS for one): url must name the port actually bound.
        bound = server.get_port()
        if self.port not in (0, bound):
            log.warning("ring view: port %d is taken; serving on %d instead", self.port, bound)
        self.port = bound
        # Embedded in the dashboard: viser's own panel is a thin strip at the right edge (one
        # click opens it) rather than a box over the scene.
        server.gui.configure_theme(show_logo=False, show_share_button=False)
        server.gui.main_panel.dock_right()
        server.gui.main_panel.minimize()
        server.on_client_connect(_dismiss_software_notice)
        try:
            with server.atomic():
                self._scene = RingScene(server, self.layout, MIN_RANGE_N)
        except BaseException:
            self.close()
            raise
        self._thread = threading.Thread(target=self._render_loop, name="ring-view", daemon=True)
        self._thread.start()

    def close(self) -> None:
        """Stop the render thread and the server; safe to call twice or before start()."""
        self._stop.set()
        thread, self._thread = self._thread, None
        if thread is not None:
            thread.join(timeout=5.0)
        server, self._server = self._server, None
        self._scene = None
        if server is not None:
            server.stop()

    def reset_run(self, object_name: str, contact_m: list[float] | float | None) -> None:
        """A new run: forget the history (the surface clears), restart the colour range, and
        show its object. contact_m is where each bellow first touches the object (m, one value
        or five): the object is drawn with radius R0 − x_c along each bellow; None draws none.
        """
        if contact_m is not None:
            contact = np.asarray(contact_m, dtype=float)
            if contact.shape not in ((), (N_BELLOWS,)):
                raise ValueError(f"contact_m: expected 1 or {N_BELLOWS} values, got {contact_m}")
        with self._lock:
            self._pending_run = _PendingRun(object_name, contact_m)
            self._pending_idle = False
            self._live = True
            self._forget_run()

    def end_run(self) -> None:
        """The run ended (the rig is vented): show the rig idle and at rest until the next
        reset_run(), and ignore pushes until then. O(1), thread-safe, never renders."""
        with self._lock:
            self._pending_run = None
            self._pending_idle = True
            self._live = False
            self._forget_run()

    def _forget_run(self) -> None:
        """Under the lock: the history (the surface clears), the latest sample, the range."""
        self._history.clear()
        self._clear_surface = True
        self._latest = None
        self._peak_n = 0.0

    def push(
        self,
        t_s: float,
        ref_m: ArrayLike,
        admit_ref_m: ArrayLike,
        disp_m: ArrayLike,
        force_n: ArrayLike,
    ) -> None:
        """Store the latest sample (SI, five values each); O(1), thread-safe, never renders."""
        frame = Frame(
            float(t_s),
            _five("ref_m", ref_m),
            _five("admit_ref_m", admit_ref_m),
            _five("disp_m", disp_m),
            _five("force_n", force_n),
        )
        with self._lock:
            if not self._live:
                return
            self._latest = frame
            self._sample_count += 1
            self._history.offer(frame.t_s, frame.disp_m, frame.force_n)
            self._peak_n = max(self._peak_n, float(np.max(frame.force_n)))

    def push_history(self, t_s: ArrayLike, disp_m: ArrayLike, force_n: ArrayLike) -> None:
        """Every sample of a batch for the surface and the colour range: t_s (k,), disp_m and
        force_n (k, 5), SI. The history keeps one row per 1/history_hz of run time, so a run
        simulated faster than real time fills the surface as densely as a real-time one."""
        t = np.asarray(t_s, dtype=float).reshape(-1)
        disp = np.asarray(disp_m, dtype=float).reshape(t.size, N_BELLOWS)
        force = np.asarray(force_n, dtype=float).reshape(t.size, N_BELLOWS)
        with self._lock:
            if not self._live:
                return
            for k in range(t.size):
                self._history.offer(float(t[k]), disp[k], force[k])
            if t.size:
                self._peak_n = max(self._peak_n, float(np.max(force)))

    def _render_loop(self) -> None:
        period_s = 1.0 / self.render_hz
        next_s = time.monotonic()
        state = _Drawn()
        while not self._stop.is_set():
            next_s += period_s
            now = time.monotonic()
            # Behind by more than a period (a slow frame): skip ahead rather than burst.
            next_s = max(next_s, now)
            if self._stop.wait(max(0.0, next_s - now)):
                return
            try:
                self._render_once(state, now)
            except Exception:
                # A bad frame must not end the view for the rest of the service's life.
                log.exception("ring view: frame failed; continuing with the next sample")
                state.samples = -1

    def _render_once(self, state: _Drawn, now_s: float) -> None:
        """Draw what changed since `state` (and update it)."""
        with self._lock:
            pending, self._pending_run = self._pending_run, None
            idle, self._pending_idle = self._pending_idle, False
            clear, self._clear_surface = self._clear_surface, False
            frame, count = self._latest, self._sample_count
            vmax = nice_range(self._peak_n)
            version = self._history.version
            due = now_s - state.surface_s >= 1.0 / self.surface_hz
            grown = (version != state.history or vmax != state.vmax) and len(self._history) > 1
            rows = self._history.snapshot() if grown and due else None
        scene, server = self._scene, self._server
        if scene is None or server is None:
            return
        with server.atomic():
            if idle:
                scene.show_idle()
                state.vmax = scene.vmax_n
            if pending is not None:
                scene.show_object(pending.object_name, pending.contact_m)
            if clear:
                scene.clear_surface()
            if vmax != state.vmax:
                scene.set_range(vmax)
                state.vmax = vmax
            if frame is not None and count != state.samples:
                scene.draw(frame)
                self._frames += 1
                state.samples = count
            if rows is not None:
                scene.draw_surface(*rows)
                self._surfaces += 1
                state.history, state.surface_s = version, now_s


@dataclass
class _Drawn:
    """What the render thread last drew: sample count, history version, range, surface time."""

    samples: int = 0
    history: int = -1
    vmax: float = MIN_RANGE_N
    surface_s: float = -1e9
