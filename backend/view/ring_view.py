"""RingView: the live 3D view of the ring, served by viser on its own port.

Producers (the service's sample stream) call push() at any rate; it only stores the latest sample
and, every 1/history_hz, one history row, under a lock: O(1), never rendering. A daemon render
thread wakes at render_hz, and if a new sample arrived since its last frame, draws it inside
`server.atomic()` (and the space-time surface when the history grew). So the view never runs in,
or slows, the control loop, and a burst of pushes costs one frame.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass

import numpy as np
import viser
from numpy.typing import ArrayLike

from backend.view.geometry import N_BELLOWS
from backend.view.scene import Frame, RingScene
from backend.view.spacetime import SampleHistory, SurfaceLayout

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class _PendingRun:
    object_name: str
    contact_m: list[float] | float | None


def _five(name: str, value: ArrayLike) -> np.ndarray:
    array = np.array(value, dtype=float).reshape(-1)
    if array.shape != (N_BELLOWS,):
        raise ValueError(f"{name}: expected {N_BELLOWS} values, found shape {array.shape}")
    return array


class RingView:
    """The viser view of the five bellows, the object, the reference and the space-time surface.

    force_max_n is the top of the force colour map (N); render_hz the frame rate; layout the
    space-time surface (window, history rate, placement).
    """

    def __init__(
        self,
        host: str,
        port: int,
        *,
        force_max_n: float = 1.0,
        render_hz: float = 25.0,
        layout: SurfaceLayout | None = None,
    ) -> None:
        if not force_max_n > 0:
            raise ValueError(f"force_max_n must be > 0, got {force_max_n}")
        if not render_hz > 0:
            raise ValueError(f"render_hz must be > 0, got {render_hz}")
        self.host = host
        self.port = port
        self.force_max_n = force_max_n
        self.render_hz = render_hz
        self.layout = layout or SurfaceLayout()
        self._lock = threading.Lock()
        self._latest: Frame | None = None
        self._sample_count = 0
        self._history = SampleHistory(self.layout.n_rows, 1.0 / self.layout.history_hz)
        self._pending_run: _PendingRun | None = None
        self._clear_surface = False
        self._frames = 0
        self._stop = threading.Event()
        self._server: viser.ViserServer | None = None
        self._scene: RingScene | None = None
        self._thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}"

    @property
    def frames_rendered(self) -> int:
        """Frames drawn so far (a frame is drawn only when a new sample arrived)."""
        return self._frames

    def start(self) -> None:
        """Start the viser server, build the scene once and the render thread."""
        if self._server is not None:
            raise RuntimeError("RingView already started; close() it first")
        self._stop.clear()
        server = viser.ViserServer(host=self.host, port=self.port, verbose=False)
        self._server = server
        # viser moves to the next free port when the requested one is taken (and port 0 asks the
        # OS for one): url must name the port actually bound.
        bound = server.get_port()
        if self.port not in (0, bound):
            log.warning("ring view: port %d is taken; serving on %d instead", self.port, bound)
        self.port = bound
        # The view is embedded in the dashboard: its own control panel starts minimised so it
        # does not cover the ring (one click on its bar opens it).
        server.gui.main_panel.minimize()
        try:
            with server.atomic():
                self._scene = RingScene(server, self.force_max_n, self.layout)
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
        """A new run: forget the history (the surface clears) and show its object.

        contact_m is where each bellow first touches the object (m, one value or five): the
        object is drawn with radius R0 − x_c along each bellow; None draws no object.
        """
        if contact_m is not None:
            contact = np.asarray(contact_m, dtype=float)
            if contact.shape not in ((), (N_BELLOWS,)):
                raise ValueError(f"contact_m: expected 1 or {N_BELLOWS} values, got {contact_m}")
        with self._lock:
            self._pending_run = _PendingRun(object_name, contact_m)
            self._history.clear()
            self._clear_surface = True
            self._latest = None

    def push(
        self,
        t_s: float,
        ref_m: ArrayLike,
        admit_ref_m: ArrayLike,
        disp_m: ArrayLike,
        force_n: ArrayLike,
    ) -> None:
        """Store one sample (SI, five values each); O(1), thread-safe, never renders."""
        frame = Frame(
            float(t_s),
            _five("ref_m", ref_m),
            _five("admit_ref_m", admit_ref_m),
            _five("disp_m", disp_m),
            _five("force_n", force_n),
        )
        with self._lock:
            self._latest = frame
            self._sample_count += 1
            self._history.offer(frame.t_s, frame.disp_m, frame.force_n)

    def _render_loop(self) -> None:
        period_s = 1.0 / self.render_hz
        next_s = time.monotonic()
        drawn_samples = 0
        drawn_history = -1
        while not self._stop.is_set():
            next_s += period_s
            now = time.monotonic()
            # Behind by more than a period (a slow frame): skip ahead rather than burst.
            next_s = max(next_s, now)
            if self._stop.wait(max(0.0, next_s - now)):
                return
            try:
                drawn_samples, drawn_history = self._render_once(drawn_samples, drawn_history)
            except Exception:
                # A bad frame must not end the view for the rest of the service's life.
                log.exception("ring view: frame failed; continuing with the next sample")
                drawn_samples = -1

    def _render_once(self, drawn_samples: int, drawn_history: int) -> tuple[int, int]:
        """Draw the state if it changed since (drawn_samples, drawn_history); returns the new."""
        with self._lock:
            pending, self._pending_run = self._pending_run, None
            clear, self._clear_surface = self._clear_surface, False
            frame, count = self._latest, self._sample_count
            version = self._history.version
            changed = version != drawn_history and len(self._history) > 0
            rows = self._history.snapshot() if changed else None
        scene, server = self._scene, self._server
        if scene is None or server is None:
            return drawn_samples, drawn_history
        with server.atomic():
            if pending is not None:
                scene.show_object(pending.object_name, pending.contact_m)
            if clear:
                scene.clear_surface()
            if frame is not None and count != drawn_samples:
                scene.draw(frame)
                self._frames += 1
            if rows is not None:
                scene.draw_surface(*rows)
        return count, version
