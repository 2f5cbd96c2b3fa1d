"""The viser scene of the ring: every node built once under a name, then only moved.

World units are centimetres (WORLD_PER_M = 100); geometry and layout come in metres
(backend.view.geometry, layout, spacetime) and are scaled here, at the edge. The ring's nodes
hang under /ring, a frame at the ring's centre (T_world_ring), so bellow geometry stays in the
ring frame. The scene is cheap to draw: default lights without shadows, no environment map,
a few boxes, thin lines, labels sized in the scene, and one surface mesh with vertex colours
(sent as GLB, its only way to carry per-vertex colour). Not thread-safe: one thread (the
view's render thread, or start() before it runs) calls these methods.
"""

from __future__ import annotations

import io
from dataclasses import dataclass

import numpy as np
import trimesh
import viser
from numpy.typing import NDArray

from backend.view import geometry as geo
from backend.view import layout as lay
from backend.view.colormap import MIN_RANGE_N, viridis_rgb
from backend.view.spacetime import (
    SurfaceLayout,
    data_span_s,
    front_wall,
    surface_axes,
    surface_faces,
    surface_geometry,
    time_axis,
)

FloatArray = geo.FloatArray
WORLD_PER_M = 100.0
MIN_BODY_M = 1e-4
OBJECT_COLOURS = {"balloon": (215, 70, 80), "gelatin-round": (240, 190, 90)}
DEFAULT_OBJECT_COLOUR = (230, 170, 110)
AXIS_COLOUR = (90, 96, 104)
#: The surface's front wall (front_wall): a neutral grey, no force colour.
SKIRT_COLOUR = (196, 202, 210)
#: What the ring shows between runs: the rig idle, vented, every bellow at rest (x = 0, no force).
IDLE_TEXT = "idle · vented"
LABEL_ROOT = "/labels"
#: Lines a fixed number of pixels wide (viser's world-unit lines take a second blended pass).
FRAME_LINE_PX = 2.0  # line widths in screen pixels
THIN_LINE_PX = 1.0


@dataclass(frozen=True)
class Frame:
    """The latest sample of the five bellows (SI), as the render thread draws it."""

    t_s: float
    ref_m: FloatArray
    admit_ref_m: FloatArray
    disp_m: FloatArray
    force_n: FloatArray


#: The rig at rest: every bellow at x = 0 with no force, reference and admittance target at 0.
REST = Frame(0.0, np.zeros(geo.N_BELLOWS), np.zeros(geo.N_BELLOWS), np.zeros(geo.N_BELLOWS),
             np.zeros(geo.N_BELLOWS))  # fmt: skip


def _w(value_m: FloatArray | float | tuple[float, ...]) -> FloatArray:
    """Metres → world units."""
    return np.asarray(value_m, dtype=float) * WORLD_PER_M


def _w32(value_m: FloatArray) -> NDArray[np.float32]:
    """Metres → world units as float32, the type viser stores vertices and points in."""
    return (np.asarray(value_m) * WORLD_PER_M).astype(np.float32)


def _rgb(colour: NDArray[np.uint8]) -> tuple[int, int, int]:
    return int(colour[0]), int(colour[1]), int(colour[2])


def framing_points_m(layout: SurfaceLayout) -> FloatArray:
    """Points the camera must keep in the panel: every label, the ring and the surface box."""
    labels = [*lay.ring_labels("gelatin-irregular"), *lay.legend_ticks(0.25)]
    labels += surface_axes(layout)[1]
    for span in layout.spans_s:
        labels += time_axis(layout, span)[1]
    points = [label.position_m for label in labels]
    for angle in np.linspace(0, 2 * np.pi, 16, endpoint=False):
        points.append(lay.ring_point_m(geo.BASE_RADIUS_M, float(angle)))
    x0, y0, z0 = layout.origin_m
    top = layout.z_of_disp(31.2e-3)
    for x in (x0, x0 + layout.width_m):
        for y in (y0, y0 + layout.depth_m):
            points += [(x, y, z0), (x, y, top)]
    return np.array(points, dtype=float)


class RingScene:
    """Handles of every node of the ring view, and the per-frame property assignments."""

    def __init__(self, server: viser.ViserServer, layout: SurfaceLayout, vmax_n: float):
        self.server = server
        self.layout = layout
        self.vmax_n = vmax_n
        self._wxyz = geo.yaw_wxyz(geo.bellow_angles_rad())
        scene = server.scene
        scene.configure_default_lights(enabled=True, cast_shadow=False)
        scene.configure_environment_map(None)
        # soft light from everywhere, so the sides of the bellows keep their force colour
        scene.add_light_ambient("/light/ambient", intensity=1.2)
        self.labels: dict[str, viser.LabelHandle] = {}
        self._build_ring(scene)
        self._build_legend(scene)
        self._build_surface(scene)
        self._frame_camera(server)
        self.show_idle()

    # -- building -------------------------------------------------------------------------

    def _label(self, scene: viser.SceneApi, label: lay.Label) -> viser.LabelHandle:
        handle = scene.add_label(
            f"{LABEL_ROOT}/{label.name}",
            label.text,
            position=tuple(_w(label.position_m)),
            font_size_mode="scene",
            font_scene_height=float(_w(label.font_m)),
            anchor=label.anchor,  # type: ignore[arg-type]
        )
        self.labels[label.name] = handle
        return handle

    def _build_ring(self, scene: viser.SceneApi) -> None:
        scene.add_frame("/ring", show_axes=False, position=tuple(_w(lay.RING_CENTRE_M)))
        base = _w(geo.circle_segments_m(geo.BASE_RADIUS_M))
        scene.add_line_segments(
            "/ring/frame", base, AXIS_COLOUR, thickness=FRAME_LINE_PX, thickness_units="screen"
        )
        lumen = _w(geo.circle_segments_m(geo.LUMEN_RADIUS_M))
        scene.add_line_segments(
            "/ring/lumen", lumen, (170, 176, 184), thickness=THIN_LINE_PX, thickness_units="screen"
        )
        section = geo.BELLOW_WIDTH_M * WORLD_PER_M
        self.bellows: list[viser.BoxHandle] = []
        self.ghosts: list[viser.BoxHandle] = []
        self.refs: list[viser.BoxHandle] = []
        low = _rgb(viridis_rgb(np.zeros(1), 1.0)[0])
        for i in range(geo.N_BELLOWS):
            q = self._wxyz[i]
            self.bellows.append(
                scene.add_box(f"/ring/bellow/{i}", low, (1.0, section, section), wxyz=q)
            )
            ghost = (1.0, 1.15 * section, 1.15 * section)
            self.ghosts.append(
                scene.add_box(f"/ring/ghost/{i}", (150, 185, 240), ghost, opacity=0.3, wxyz=q)
            )
            marker = (0.06, 1.4 * section, 1.4 * section)
            self.refs.append(scene.add_box(f"/ring/ref/{i}", (255, 140, 0), marker, wxyz=q))
        vertices, faces = geo.object_mesh_m(geo.LUMEN_RADIUS_M / 2)
        self.object = scene.add_mesh_simple(
            "/ring/object", _w(vertices), faces, color=DEFAULT_OBJECT_COLOUR, opacity=0.75
        )
        self.object.visible = False
        for label in lay.ring_labels(""):
            self._label(scene, label)

    def _build_legend(self, scene: viser.SceneApi) -> None:
        """The force colour bar: LEGEND_STEPS cells of the map, ticks at 0, half and the top."""
        centres, height = lay.legend_cells_m()
        width = lay.LEGEND_X_M[1] - lay.LEGEND_X_M[0]
        s = (np.arange(lay.LEGEND_STEPS) + 0.5) / lay.LEGEND_STEPS
        for k, (centre, colour) in enumerate(zip(centres, viridis_rgb(s, 1.0), strict=True)):
            size = (float(_w(width)), float(_w(height)), 0.05)
            scene.add_box(f"/legend/cell/{k}", _rgb(colour), size, position=tuple(_w(centre)))
        for label in lay.legend_ticks(self.vmax_n):
            self._label(scene, label)

    def _build_surface(self, scene: viser.SceneApi) -> None:
        segments, labels = surface_axes(self.layout)
        scene.add_line_segments(
            "/spacetime/axes",
            _w(segments),
            AXIS_COLOUR,
            thickness=THIN_LINE_PX,
            thickness_units="screen",
        )
        for label in labels:
            self._label(scene, label)
        self.span_s = self.layout.spans_s[0]
        segments, labels = time_axis(self.layout, self.span_s)
        self.time_axis = scene.add_line_segments(
            "/spacetime/time_axis",
            _w(segments),
            AXIS_COLOUR,
            thickness=THIN_LINE_PX,
            thickness_units="screen",
        )
        for label in labels:
            self._label(scene, label)
        self.surface: viser.GlbHandle | None = None
        # the wall's vertices change with every surface; its faces never do
        n = self.layout.n_cols
        self.front = scene.add_mesh_simple(
            "/spacetime/front",
            np.zeros((2 * n, 3), np.float32),
            surface_faces(2, n)[:, ::-1],
            color=SKIRT_COLOUR,
            side="double",
            cast_shadow=False,
            receive_shadow=False,
        )
        self.front.visible = False

    def set_span(self, span_s: float) -> None:
        """The time axis's span (s): its tick lines and labels move (only when it changes)."""
        if span_s == self.span_s:
            return
        self.span_s = span_s
        segments, labels = time_axis(self.layout, span_s)
        self.time_axis.points = _w32(segments)
        for label in labels:
            handle = self.labels[label.name]
            handle.text = label.text
            handle.position = tuple(_w(label.position_m))

    def _frame_camera(self, server: viser.ViserServer) -> None:
        look_at, distance = lay.frame_points(framing_points_m(self.layout), lay.PANEL_ASPECT)
        camera = server.initial_camera
        camera.fov = lay.CAMERA_FOV_RAD
        camera.look_at = tuple(_w(look_at))
        camera.position = tuple(_w(look_at + distance * lay.camera_direction()))
        camera.up = (0.0, 0.0, 1.0)

    # -- per frame ------------------------------------------------------------------------

    def show_object(self, name: str, contact_m: list[float] | float | None) -> None:
        """The object of a new run in the lumen centre (its name above the ring)."""
        self.labels["object"].text = name
        if contact_m is None:
            self.object.visible = False
            return
        vertices, _ = geo.object_mesh_m(np.asarray(contact_m, dtype=float))
        self.object.vertices = _w32(vertices)
        self.object.color = OBJECT_COLOURS.get(name, DEFAULT_OBJECT_COLOUR)
        self.object.visible = True

    def show_idle(self) -> None:
        """The rig between runs (idle, vented, at rest): bellows at x = 0 without force, no
        object, no surface, the shortest time axis and the least colour range."""
        self.labels["object"].text = IDLE_TEXT
        self.object.visible = False
        self.clear_surface()
        self.set_span(self.layout.spans_s[0])
        self.set_range(MIN_RANGE_N)
        self.draw(REST)

    def set_range(self, vmax_n: float) -> None:
        """The top of the force colour range (N): the legend's ticks follow."""
        self.vmax_n = vmax_n
        for label in lay.legend_ticks(vmax_n):
            self.labels[label.name].text = label.text

    def clear_surface(self) -> None:
        self.front.visible = False
        if self.surface is not None:
            self.surface.visible = False

    def draw(self, frame: Frame) -> None:
        """Bellows (coloured by force on the run's range), ghosts at x_r, markers at x_d."""
        centres, lengths = geo.bellow_bodies_m(frame.disp_m)
        ghost_centres, ghost_lengths = geo.bellow_bodies_m(frame.admit_ref_m)
        ref_tips = geo.tip_points_m(frame.ref_m)
        colours = viridis_rgb(frame.force_n, self.vmax_n)
        for i in range(geo.N_BELLOWS):
            body = self.bellows[i]
            body.position = _w(centres[i])
            body.scale = (float(_w(max(lengths[i], MIN_BODY_M))), 1.0, 1.0)
            body.color = _rgb(colours[i])
            ghost = self.ghosts[i]
            ghost.position = _w(ghost_centres[i])
            ghost.scale = (float(_w(max(ghost_lengths[i], MIN_BODY_M))), 1.0, 1.0)
            self.refs[i].position = _w(ref_tips[i])

    def _draw_front_wall(self, surface_m: FloatArray) -> None:
        """The wall under the surface's front edge, one grey mesh (front_wall)."""
        self.front.vertices = _w32(front_wall(self.layout, surface_m))
        self.front.visible = True

    def draw_surface(self, t_s: FloatArray, disp_m: FloatArray, force_n: FloatArray) -> None:
        """The space-time surface from the history rows (oldest first), one GLB mesh."""
        span_s = data_span_s(self.layout, t_s)
        vertices, force = surface_geometry(self.layout, t_s, disp_m, force_n, span_s)
        if len(vertices) < 2 * self.layout.n_cols:
            return
        self.set_span(span_s)
        self._draw_front_wall(vertices)
        rows = len(vertices) // self.layout.n_cols
        colours = np.concatenate(
            [viridis_rgb(force, self.vmax_n), np.full((len(force), 1), 255, np.uint8)], axis=1
        )
        # Rows run oldest (back, +y) to newest (front): reversed winding faces up (+z).
        faces = surface_faces(rows, self.layout.n_cols)[:, ::-1]
        mesh = trimesh.Trimesh(_w(vertices), faces, vertex_colors=colours, process=False)
        with io.BytesIO() as buffer:
            mesh.export(buffer, file_type="glb")
            data = buffer.getvalue()
        if self.surface is None:
            self.surface = self.server.scene.add_glb(
                "/spacetime/surface", data, cast_shadow=False, receive_shadow=False
            )
        else:
            self.surface.glb_data = data
            self.surface.visible = True
