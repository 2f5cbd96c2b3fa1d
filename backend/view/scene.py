"""The viser scene of the ring: every node built once under a name, then only moved.

World units are centimetres (WORLD_PER_M = 100): the ring is a few units across, which suits
viser's default camera, near plane and label sizes. Geometry comes in metres from
backend.view.geometry / spacetime and is scaled here, at the edge. Not thread-safe: one thread
(the view's render thread, or start() before it runs) calls these methods.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import viser
from numpy.typing import NDArray

from backend.view import geometry as geo
from backend.view.colormap import viridis_rgb
from backend.view.spacetime import SurfaceLayout, surface_faces, surface_geometry

FloatArray = geo.FloatArray
WORLD_PER_M = 100.0
BELLOW_HEIGHT_M = geo.BELLOW_WIDTH_M
#: Force arrows: 20 mm per newton, so 1 N is about the bellow travel.
ARROW_M_PER_N = 20e-3
#: Forces below this are drawn without an arrow (sensor noise is a few mN).
ARROW_MIN_FORCE_N = 5e-3
MIN_BODY_M = 1e-4
OBJECT_COLOURS = {"balloon": (215, 70, 80), "gelatin-round": (240, 190, 90)}
DEFAULT_OBJECT_COLOUR = (230, 170, 110)


@dataclass(frozen=True)
class Frame:
    """The latest sample of the five bellows (SI), as the render thread draws it."""

    t_s: float
    ref_m: FloatArray
    admit_ref_m: FloatArray
    disp_m: FloatArray
    force_n: FloatArray


def _w(value_m: FloatArray | float) -> FloatArray:
    """Metres → world units."""
    return np.asarray(value_m, dtype=float) * WORLD_PER_M


def _w32(value_m: FloatArray) -> NDArray[np.float32]:
    """Metres → world units as float32, the type viser stores vertices and points in."""
    return (np.asarray(value_m) * WORLD_PER_M).astype(np.float32)


def _rgb(colour: NDArray[np.uint8]) -> tuple[int, int, int]:
    return int(colour[0]), int(colour[1]), int(colour[2])


class RingScene:
    """Handles of every node of the ring view, and the per-frame property assignments."""

    def __init__(self, server: viser.ViserServer, force_max_n: float, layout: SurfaceLayout):
        self.server = server
        self.force_max_n = force_max_n
        self.layout = layout
        self._wxyz = geo.yaw_wxyz(geo.bellow_angles_rad())
        scene = server.scene
        self._build_ring(scene)
        self._build_legend(scene)
        self._build_surface(scene)
        self.status = scene.add_label("/status", "waiting for samples", position=(-6.0, 6.0, 0))
        server.initial_camera.position = (4.0, -11.0, 19.0)
        server.initial_camera.look_at = (4.0, 0.0, 0.0)

    def _build_ring(self, scene: viser.SceneApi) -> None:
        scene.add_frame("/ring", show_axes=False)
        grey = (120, 120, 120)
        scene.add_line_segments(
            "/ring/frame", _w(geo.circle_segments_m(geo.BASE_RADIUS_M)), grey, thickness=0.15
        )
        scene.add_line_segments(
            "/ring/lumen", _w(geo.circle_segments_m(geo.LUMEN_RADIUS_M)), (190, 190, 190)
        )
        section = geo.BELLOW_WIDTH_M * WORLD_PER_M
        self.bellows: list[viser.BoxHandle] = []
        self.ghosts: list[viser.BoxHandle] = []
        self.refs: list[viser.BoxHandle] = []
        self.arrows: list[viser.ArrowsHandle] = []
        for i in range(geo.N_BELLOWS):
            q = self._wxyz[i]
            self.bellows.append(
                scene.add_box(f"/ring/bellow/{i}", (68, 1, 84), (1.0, section, section), wxyz=q)
            )
            self.ghosts.append(
                scene.add_box(
                    f"/ring/ghost/{i}",
                    (200, 220, 255),
                    (1.0, 1.15 * section, 1.15 * section),
                    opacity=0.25,
                    wxyz=q,
                    cast_shadow=False,
                )
            )
            self.refs.append(
                scene.add_box(
                    f"/ring/ref/{i}", (255, 140, 0), (0.05, 1.4 * section, 1.4 * section), wxyz=q
                )
            )
            self.arrows.append(
                scene.add_arrows(
                    f"/ring/force/{i}",
                    np.zeros((1, 2, 3)),
                    (230, 60, 50),
                    shaft_radius=0.06,
                    head_radius=0.15,
                    head_length=0.3,
                    visible=False,
                )
            )
        vertices, faces = geo.object_mesh_m(geo.LUMEN_RADIUS_M / 2)
        self.object = scene.add_mesh_simple(
            "/ring/object", _w(vertices), faces, color=DEFAULT_OBJECT_COLOUR, opacity=0.75
        )
        self.object.visible = False
        self.object_label = scene.add_label("/ring/object_label", "", position=(0, 0, 3.0))

    def _build_legend(self, scene: viser.SceneApi) -> None:
        """A colour bar of the force map, 0..force_max_n, beside the ring."""
        n = 32
        y = np.linspace(-4.0, 4.0, n + 1)
        points = np.stack([np.full(n + 1, -6.0), y, np.zeros(n + 1)], axis=-1)
        segments = np.stack([points[:-1], points[1:]], axis=1)
        s = np.linspace(0.0, 1.0, n + 1)
        colours = viridis_rgb(np.stack([s[:-1], s[1:]], axis=1), 1.0)
        scene.add_line_segments("/legend/force_bar", segments, colours, thickness=0.5)
        scene.add_label("/legend/min", "0 N", position=(-5.5, -4.0, 0))
        scene.add_label("/legend/max", f"{self.force_max_n:g} N", position=(-5.5, 4.0, 0))
        scene.add_label("/legend/title", "force", position=(-6.5, 4.8, 0))

    def _build_surface(self, scene: viser.SceneApi) -> None:
        lay = self.layout
        vertices, _ = surface_geometry(lay, [0.0], np.zeros((1, 5)), np.zeros((1, 5)))
        faces = surface_faces(lay.n_rows, lay.n_cols)
        self.surface = scene.add_mesh_simple(
            "/spacetime/surface",
            _w(vertices),
            faces,
            color=(170, 170, 175),
            opacity=0.55,
            side="double",
            visible=False,
        )
        cell = _w(lay.width_m / (lay.n_cols - 1))
        self.surface_colour = scene.add_point_cloud(
            "/spacetime/force",
            _w(vertices),
            viridis_rgb(np.zeros(len(vertices)), self.force_max_n),
            point_size=float(cell),
            point_shading="flat",
            visible=False,
        )
        x0, y0, _ = (float(v) for v in _w(np.array(lay.origin_m)))
        width, depth = float(_w(lay.width_m)), float(_w(lay.depth_m))
        for i, angle in enumerate(geo.bellow_angles_rad()):
            x = x0 + width * angle / (2 * np.pi)
            scene.add_label(f"/spacetime/label/bellow/{i}", f"{i}", position=(x, y0 + depth, 0))
        scene.add_label("/spacetime/label/now", "now", position=(x0 + width, y0 + depth, 0))
        scene.add_label(
            "/spacetime/label/oldest", f"−{lay.window_s:g} s", position=(x0 + width, y0, 0)
        )
        scene.add_label(
            "/spacetime/label/title", "angle × time, height = x", position=(x0, y0 - 1.0, 0)
        )

    def show_object(self, name: str, contact_m: list[float] | float | None) -> None:
        """The object of a new run in the lumen centre; nothing for contact_m None."""
        self.object_label.text = name
        if contact_m is None:
            self.object.visible = False
            return
        vertices, _ = geo.object_mesh_m(np.asarray(contact_m, dtype=float))
        self.object.vertices = _w32(vertices)
        self.object.color = OBJECT_COLOURS.get(name, DEFAULT_OBJECT_COLOUR)
        self.object.visible = True

    def clear_surface(self) -> None:
        self.surface.visible = False
        self.surface_colour.visible = False

    def draw(self, frame: Frame) -> None:
        """Bellows, ghosts, reference markers, arrows and status for one sample."""
        centres, lengths = geo.bellow_bodies_m(frame.disp_m)
        ghost_centres, ghost_lengths = geo.bellow_bodies_m(frame.admit_ref_m)
        ref_tips = geo.tip_points_m(frame.ref_m)
        arrows = geo.force_arrows_m(frame.disp_m, frame.force_n, ARROW_M_PER_N, BELLOW_HEIGHT_M)
        colours = viridis_rgb(frame.force_n, self.force_max_n)
        for i in range(geo.N_BELLOWS):
            body = self.bellows[i]
            body.position = _w(centres[i])
            body.scale = (float(_w(max(lengths[i], MIN_BODY_M))), 1.0, 1.0)
            body.color = _rgb(colours[i])
            ghost = self.ghosts[i]
            ghost.position = _w(ghost_centres[i])
            ghost.scale = (float(_w(max(ghost_lengths[i], MIN_BODY_M))), 1.0, 1.0)
            self.refs[i].position = _w(ref_tips[i])
            shown = bool(frame.force_n[i] > ARROW_MIN_FORCE_N)
            if shown:
                self.arrows[i].points = _w32(arrows[i : i + 1])
            self.arrows[i].visible = shown
        self.status.text = (
            f"t = {frame.t_s:7.2f} s   max force {float(np.max(frame.force_n)):.3f} N"
        )

    def draw_surface(self, t_s: FloatArray, disp_m: FloatArray, force_n: FloatArray) -> None:
        """The space-time surface from the history rows (oldest first)."""
        vertices, force = surface_geometry(self.layout, t_s, disp_m, force_n)
        world = _w32(vertices)
        self.surface.vertices = world
        self.surface_colour.points = world.astype(np.float16)
        self.surface_colour.colors = viridis_rgb(force, self.force_max_n)
        self.surface.visible = True
        self.surface_colour.visible = True
