"""``tooluse view``: a recording in the browser, through viser (a three.js client shipped inside the
viser wheel, so it works offline).

:func:`serve` starts a viser server on ``host:port`` showing the recording with a timeline slider
(the trial's components marked on it, a play button) and the figures beside it; :class:`Viewer`
moves it to a time (:meth:`Viewer.set_time`, what the slider does). :func:`export_html` writes one
self-contained page that plays the recording without a server (viser's scene serializer and its
static client), for reports.

viser is imported here only (``tooluse --help`` must not load it).
"""

from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from ._document import Recording

#: how the timeline names and colours the components of a trajectory
SPAN_NAMES = {"preparation": "prep", "contact": "contact", "functional": "function", "finishing": "finish",
              "settle": "settle"}
_FORCE_M_PER_N = 0.01  # a contact force of 1 N is drawn 1 cm long, at most 10 cm
_FRICTION_RGB = (230, 190, 0)  # friction (lateral) forces, beside the normal forces' red


def _wxyz(q_xyzw: np.ndarray) -> np.ndarray:
    return np.array([q_xyzw[3], q_xyzw[0], q_xyzw[1], q_xyzw[2]])


def _rgb(rgba: tuple[float, ...]) -> tuple[int, int, int]:
    return tuple(int(round(255 * min(max(c, 0.0), 1.0))) for c in rgba[:3])  # type: ignore[return-value]


def look_at(rec: Recording) -> tuple[np.ndarray, np.ndarray]:
    """``(camera position, target)`` (world, m) framing where the action is: the tool paths and the
    goal when recorded, else the bodies that moved."""
    pts = [ln.points.array() for ln in rec.lines]
    pts += [np.array([m.pose[:3]]) for m in rec.markers]
    pts += [c.points.array() for c in rec.clouds]
    if not pts:
        pts = [b.poses.array()[:, :3] for b in rec.bodies if b.poses.shape[0] > 1] or [np.zeros((1, 3))]
    P = np.concatenate(pts)
    lo, hi = np.percentile(P, 5, axis=0), np.percentile(P, 95, axis=0)  # a few far points do not zoom out
    target = (lo + hi) / 2
    r = max(0.45, 1.1 * float(np.linalg.norm(hi - lo)))
    return target + r * np.array([1.1, -1.1, 0.9]), target


class Scene:
    """The recording's nodes in a viser scene, and :meth:`show` to put them at a time."""

    def __init__(self, scene: Any, rec: Recording) -> None:
        self.rec = rec
        self.times = rec.times.array().astype(float)
        self._bodies: list[tuple[Any, np.ndarray, int, int | None]] = []
        for i, b in enumerate(rec.bodies):
            P = b.poses.array().astype(float)
            frame = scene.add_frame(f"/bodies/{i}", show_axes=False, position=P[0, :3], wxyz=_wxyz(P[0, 3:]))
            for j, part in enumerate(b.parts):
                scene.add_mesh_simple(f"/bodies/{i}/{j}", part.vertices.array(), part.faces.array(),
                                      color=_rgb(part.rgba), opacity=None if part.rgba[3] >= 0.99 else part.rgba[3],
                                      cast_shadow=False, receive_shadow=False)
            self._bodies.append((frame, P, b.first, b.last))
        for i, ln in enumerate(rec.lines):
            P = ln.points.array()
            seg = np.stack([P[:-1], P[1:]], axis=1)
            scene.add_line_segments(f"/lines/{ln.kind}/{i}", seg, _rgb(ln.rgba), thickness=2.0, thickness_units="screen")
        for i, m in enumerate(rec.markers):
            scene.add_frame(f"/markers/{m.kind}/{i}", axes_length=m.size_m, axes_radius=m.size_m / 20,
                            position=np.array(m.pose[:3]), wxyz=_wxyz(np.array(m.pose[3:])))
        self._contacts = None
        if rec.contacts is not None:
            c = rec.contacts
            lateral = c.friction.array() if c.friction is not None else np.zeros((c.force.shape[0], 3), np.float32)
            self._contacts = (c.frame.array(), c.position.array(), c.normal.array(), c.force.array(), lateral)
            self._contact_node = scene.add_line_segments("/contacts/forces", np.zeros((1, 2, 3)), (255, 0, 0),
                                                         thickness=3.0, thickness_units="screen", visible=False)
            self._friction_node = scene.add_line_segments("/contacts/friction", np.zeros((1, 2, 3)), _FRICTION_RGB,
                                                          thickness=3.0, thickness_units="screen", visible=False)
        self._scene = scene
        self._clouds = sorted(rec.clouds, key=lambda c: c.t)
        self._cloud_nodes: dict[str, Any] = {}
        self.k = -1

    def _strokes(self, name: str, at: np.ndarray, force: np.ndarray, rgb: tuple[int, int, int]) -> Any:
        """Forces (M, 3) N at points (M, 3) as strokes, 1 cm per newton, at most 10 cm (hidden when none)."""
        n = np.linalg.norm(force, axis=1, keepdims=True) if len(force) else np.zeros((0, 1))
        length = np.minimum(n * _FORCE_M_PER_N, 0.1)
        d = np.divide(force, n, out=np.zeros_like(force, dtype=float), where=n > 1e-9)
        seg = np.stack([at, at + d * length], axis=1) if len(at) else np.zeros((1, 2, 3))
        return self._scene.add_line_segments(name, seg, rgb, thickness=3.0, thickness_units="screen", visible=len(at) > 0)

    def index(self, t: float) -> int:
        """The sample shown at time ``t`` (s): the last at or before it."""
        return int(np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, len(self.times) - 1))

    def show(self, t: float) -> int:
        """Put every body at its pose at time ``t`` (s), with that sample's contact forces and the
        latest point clouds; returns the sample's index."""
        k = self.index(t)
        if k == self.k:
            return k
        for frame, P, first, last in self._bodies:
            there = k >= first and (last is None or k <= last)
            frame.visible = there
            if there:
                q = P[min(k - first, len(P) - 1)]
                frame.position, frame.wxyz = q[:3], _wxyz(q[3:])
        if self._contacts is not None:
            fr, pos, nrm, f, lat = self._contacts
            at = fr == k
            self._contact_node.remove()
            self._friction_node.remove()
            self._contact_node = self._strokes("/contacts/forces", pos[at], nrm[at] * f[at, None], (255, 0, 0))
            self._friction_node = self._strokes("/contacts/friction", pos[at], lat[at], _FRICTION_RGB)
        t_k = self.times[k]
        latest: dict[str, Any] = {}
        for c in self._clouds:
            if c.t <= t_k + 1e-9:
                latest[c.name] = c
        for name, c in latest.items():
            node = self._cloud_nodes.get(name)
            if node is None or node[0] is not c:
                if node is not None:
                    node[1].remove()
                cols = c.colors.array() if c.colors is not None else (40, 160, 40)
                self._cloud_nodes[name] = (c, self._scene.add_point_cloud(f"/clouds/{name}", c.points.array(), cols,
                                                                          point_size=0.003))
        self.k = k
        return k


def figures_markdown(rec: Recording) -> str:
    """The recording's figures and its timeline's components as Markdown (the panel beside the scene)."""
    lines = [f"**{rec.title}**" if rec.title else f"**{rec.kind}**", "", "| figure | value |", "|---|---|"]
    for k, v in rec.figures.items():
        if isinstance(v, float):
            v = f"{v:.4g}"
        lines.append(f"| {k} | {v} |")
    if rec.spans:
        lines += ["", "| component | from (s) | to (s) |", "|---|---|---|"]
        lines += [f"| {s.label} | {s.t0:.2f} | {s.t1:.2f} |" for s in rec.spans]
    lines += ["", "lines: blue commanded tool path, orange reached, magenta goal, green sampled, red rejected; "
              "red strokes: contact normal forces, yellow: friction forces (1 cm per N)"]
    return "\n".join(lines)


def _marks(rec: Recording) -> tuple[float | tuple[float, str], ...] | None:
    """The timeline's marks: where each component starts, labelled unless too close to the last label."""
    gap = 0.09 * max(rec.duration_s(), 1e-6)
    marks: list[float | tuple[float, str]] = []
    last = -np.inf
    for s in rec.spans:
        if s.t0 - last >= gap:
            marks.append((round(s.t0, 3), SPAN_NAMES.get(s.label, s.label)))
            last = s.t0
        else:
            marks.append(round(s.t0, 3))
    return tuple(marks) or None


class Viewer:
    """A running viewer (:func:`serve`): ``url``, :meth:`set_time`, :meth:`close`."""

    def __init__(self, server: Any, scene: Scene, slider: Any, url: str) -> None:
        self.server, self.scene, self.slider, self.url = server, scene, slider, url
        self.goto: Any = None  # the "go to" dropdown of the components (None without spans)
        self._stop = threading.Event()

    def set_time(self, t: float) -> int:
        """Move the timeline to ``t`` (s), as the slider does; returns the sample's index."""
        self.slider.value = float(np.clip(t, self.scene.times[0], self.scene.times[-1]))
        return self.scene.show(self.slider.value)

    def close(self) -> None:
        """Stop the server."""
        self._stop.set()
        self.server.stop()


def _setup(server: Any, rec: Recording) -> None:
    """Up is +z, the camera on the action, a table-sized grid, softer light (true colours)."""
    server.scene.set_up_direction("+z")
    server.scene.configure_environment_map(None)  # no image-based light: true colours, and fast in software WebGL
    server.scene.configure_default_lights(True, cast_shadow=False)  # software WebGL draws shadows slowly
    server.scene.add_light_hemisphere("/light/sky", sky_color=(255, 255, 255), ground_color=(150, 140, 130), intensity=1.6)
    server.scene.add_grid("/grid", width=2.0, height=2.0, cell_size=0.1, position=(0.5, 0.0, -0.0005))
    pos, target = look_at(rec)
    server.initial_camera.position = tuple(pos)
    server.initial_camera.look_at = tuple(target)
    server.initial_camera.up = (0.0, 0.0, 1.0)


def serve(rec: Recording, host: str = "127.0.0.1", port: int = 8080, t: float = 0.0) -> Viewer:
    """Start a viser server on ``host:port`` showing ``rec`` at time ``t``, with a timeline (components
    marked, a play checkbox) and the figures; returns the :class:`Viewer` (the server runs in threads)."""
    import viser

    server = viser.ViserServer(host=host, port=port, label=rec.title or "tooluse", verbose=False)
    _setup(server, rec)
    scene = Scene(server.scene, rec)
    times = scene.times
    dt = max(float(np.median(np.diff(times))) if len(times) > 1 else 0.01, 1e-3)
    slider = server.gui.add_slider("time (s)", float(times[0]), float(max(times[-1], times[0] + dt)), dt,
                                   float(np.clip(t, times[0], times[-1])), marks=_marks(rec))
    play = server.gui.add_checkbox("play", False)
    goto = None
    if rec.spans:  # every component or action by name: readable however crowded the slider's marks are
        choices = [f"{i + 1}. {sp.label} ({sp.t0:.2f} s)" for i, sp in enumerate(rec.spans)]
        goto = server.gui.add_dropdown("go to", ["-", *choices], initial_value="-")
    images = {im.name: im for im in rec.images}
    img_handle = None
    if images:
        first = next(iter(images.values()))
        img_handle = server.gui.add_image(_png(first.png), label=first.name)
    server.gui.add_markdown(figures_markdown(rec))
    viewer = Viewer(server, scene, slider, f"http://{host}:{server.get_port()}/")

    @slider.on_update
    def _(_event: Any) -> None:
        scene.show(slider.value)
        if img_handle is not None:
            shown = [im for im in rec.images if im.t <= slider.value + 1e-9]
            if shown:
                img_handle.image = _png(shown[-1].png)
                img_handle.label = shown[-1].name

    viewer.goto = goto
    if goto is not None:
        @goto.on_update
        def _(_event: Any) -> None:
            if goto.value in choices:
                viewer.set_time(rec.spans[choices.index(goto.value)].t0)

    def playing() -> None:
        while not viewer._stop.is_set():
            time.sleep(1.0 / 20)
            if play.value:
                nxt = slider.value + 1.0 / 20
                slider.value = float(times[0]) if nxt > times[-1] else nxt
                scene.show(slider.value)

    threading.Thread(target=playing, daemon=True).start()
    scene.show(slider.value)
    return viewer


def _png(b64: str) -> np.ndarray:
    import base64
    import io

    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(base64.b64decode(b64))).convert("RGB"))


def export_html(rec: Recording, path: str | Path, fps: float = 20.0) -> Path:
    """A self-contained HTML page (viser's static client with the scene embedded) playing ``rec`` at
    ``fps`` frames per simulated second, with its own timeline; no server, no network needed."""
    import viser

    server = viser.ViserServer(host="127.0.0.1", port=_free_port(), verbose=False)
    try:
        _setup(server, rec)
        scene = Scene(server.scene, rec)
        scene.show(scene.times[0])
        ser = server.get_scene_serializer()
        t, t_end = float(scene.times[0]), float(scene.times[-1])
        while t < t_end:
            step = min(1.0 / fps, t_end - t)
            ser.insert_sleep(step)
            t += step
            scene.show(t)
        html = ser.as_html()
    finally:
        server.stop()
    import html as _html

    note = f"<title>{_html.escape(rec.title or 'tooluse recording')}</title>"
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    page = html.replace("<head>", "<head>" + note, 1)
    from ._player import timeline_html

    extra = figures_panel(rec) + timeline_html(rec)
    out.write_text(page.replace("</body>", extra + "</body>", 1) if "</body>" in page else page + extra)
    return out


def figures_panel(rec: Recording) -> str:
    """The figures and the components' times as a small fixed HTML panel (the player pages' stand-in for
    :func:`serve`'s GUI panel, which viser's scene serializer does not keep)."""
    import html as _html

    def cell(v: object) -> str:
        return _html.escape(f"{v:.4g}" if isinstance(v, float) else str(v))

    rows = "".join(f"<tr><td>{_html.escape(k)}</td><td>{cell(v)}</td></tr>" for k, v in rec.figures.items())
    spans = "".join(f"<tr><td>{_html.escape(sp.label)}</td><td>{sp.t0:.2f}-{sp.t1:.2f} s</td></tr>" for sp in rec.spans)
    return ('<details open style="position:fixed;top:8px;right:8px;z-index:1000;max-height:60vh;overflow:auto;'
            'max-width:32vw;background:rgba(255,255,255,0.92);font:12px sans-serif;padding:4px 8px;border:1px solid #ccc">'
            f"<summary><b>{_html.escape(rec.title or rec.kind)}</b></summary><table>{rows}</table>"
            f"<table><tr><th>component</th><th>time</th></tr>{spans}</table></details>")


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


__all__ = ["SPAN_NAMES", "Scene", "Viewer", "export_html", "figures_markdown", "figures_panel", "look_at", "serve"]
