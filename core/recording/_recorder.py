"""The recorder: collects a :class:`~._document.Recording` from a pybullet world while a run goes on.

Usage (the trial runner does this; a plugin can do the same through ``tooluse.core.recording``)::

    rec = Recorder("trial", title="push on ur5e", rate_hz=30)
    ...                                   # every physics step:
    rec.sample(world, t, label="contact")  # poses (at rate_hz), contacts, the component's span
    rec.line("commanded", "commanded", P)  # (N, 3) world points
    rec.goal(task.goal_geometry(config))
    rec.figures.update(value=1.2, success=True)
    rec.save("trial.rec")

Every pybullet body of the world (named by ``World.bodies``, a robot's links as ``robot/<link>``) is
captured once, its visual shapes as triangle meshes in its link frames, from the first sample that
sees it; then each link's pose ``T_world_link`` at every sample (at most ``rate_hz``; ``rate_hz=None``:
every call, i.e. every physics step). A body removed later is shown up to its last sample.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Iterable

import numpy as np

from ._document import Blob, BodyTrack, Cloud, Contacts, Image, Marker, MeshPart, Polyline, Recording, Span

#: colours of the standard kinds of line (RGBA)
KIND_COLOURS = {"commanded": (0.1, 0.5, 1.0, 1.0), "reached": (1.0, 0.55, 0.0, 1.0), "goal": (0.86, 0.0, 0.86, 1.0),
                "sampled": (0.2, 0.75, 0.2, 1.0), "rejected": (0.85, 0.1, 0.1, 1.0), "receiver": (0.0, 0.7, 0.7, 1.0)}


def _pq7(pos: Iterable[float], quat: Iterable[float]) -> list[float]:
    return [*map(float, pos), *map(float, quat)]


def _mat(T: np.ndarray) -> tuple[float, ...]:
    from .. import se3

    pos, quat = se3.pq_from_transform(np.asarray(T, dtype=float))
    return tuple(_pq7(pos, quat))  # type: ignore[return-value]


def _matrix(a: list[float]) -> np.ndarray:
    """The (4, 4) transform of a 7-vector pose."""
    from .. import se3

    return se3.transform_from_pq(np.asarray(a[:3]), np.asarray(a[3:]))


def _compose(a: list[float], b: list[float]) -> list[float]:
    """7-vector ``a @ b`` (pose composition)."""
    import pybullet as p

    pos, quat = p.multiplyTransforms(a[:3], a[3:], b[:3], b[3:])
    return _pq7(pos, quat)


def _invert(a: Any) -> list[float]:
    import pybullet as p

    pos, quat = p.invertTransform(list(a[0]), list(a[1]))
    return _pq7(pos, quat)


def shape_mesh(client: Any, body: int, shape: tuple, known: dict[int, Any] | None = None) -> MeshPart | None:
    """A visual shape (a row of pybullet's ``getVisualShapeData``) as a :class:`MeshPart` in its link's
    frame, or None for a shape it cannot rebuild (a plane, a missing mesh file)."""
    import pybullet as p
    import trimesh

    _, link, kind, dims, fname, lpos, lquat, rgba = shape[:8]
    m = None
    if kind == p.GEOM_BOX:
        m = trimesh.creation.box(dims[:3])
    elif kind == p.GEOM_SPHERE:
        m = trimesh.creation.icosphere(subdivisions=2, radius=dims[0])
    elif kind == p.GEOM_CYLINDER:
        m = trimesh.creation.cylinder(radius=dims[1], height=dims[0], sections=20)
    elif kind == p.GEOM_CAPSULE:
        m = trimesh.creation.capsule(radius=dims[1], height=dims[0], count=[8, 8])
    elif kind == p.GEOM_MESH:
        if fname:
            try:
                got = trimesh.load(fname.decode(), force="mesh")
                m = got.apply_scale(dims[:3]) if isinstance(got, trimesh.Trimesh) else None
            except Exception:  # a mesh file trimesh cannot read: shown by its collision points below
                m = None
        if m is None and known is not None and body in known and link == -1:
            v, f = known[body]
            m = trimesh.Trimesh(np.asarray(v, dtype=float), np.asarray(f, dtype=int), process=False)
        if m is None:
            _, pts = client.getMeshData(body, link)
            if len(pts) >= 4:
                m = trimesh.Trimesh(np.asarray(pts, dtype=float)).convex_hull
    if m is None or len(m.faces) == 0:
        return None
    T = np.eye(4)
    T[:3, :3] = np.asarray(client.getMatrixFromQuaternion(lquat)).reshape(3, 3)
    T[:3, 3] = lpos
    v = (T[:3, :3] @ np.asarray(m.vertices, dtype=float).T).T + T[:3, 3]
    return MeshPart(vertices=Blob.of(v), faces=Blob.of(m.faces, "int32"), rgba=tuple(float(c) for c in rgba))


class _Track:
    def __init__(self, name: str, parts: list[MeshPart], first: int, follows: Any = None) -> None:
        self.name, self.parts, self.first = name, parts, first
        self.poses: list[list[float]] = []
        self.follows = follows  # a visual-only track: the key of the link track it moves with


class Recorder:
    """Collects a recording (see the module docstring). ``kind`` is one of
    :data:`~._document.KINDS`; ``rate_hz`` the sampling rate of poses (None: every :meth:`sample` call);
    ``contacts``: record contact points, normal and friction forces at each sample."""

    def __init__(self, kind: str, title: str = "", rate_hz: float | None = 30.0, contacts: bool = True) -> None:
        self.kind, self.title = kind, title
        self.rate_hz = rate_hz
        self.record_contacts = contacts
        self.figures: dict[str, Any] = {}
        self.times: list[float] = []
        self._tracks: dict[tuple[int, int, int], _Track] = {}
        self._spans: list[list[Any]] = []
        self._lines: list[Polyline] = []
        self._markers: list[Marker] = []
        self._images: list[Image] = []
        self._clouds: list[Cloud] = []
        self._contacts: list[tuple[int, list[float], list[float], float, list[float]]] = []
        self._t_offset = 0.0
        self._last_t = -np.inf
        self._clients: list[Any] = []  # every client seen, kept so that id() stays unique while recording
        self._drawn: list[_Track] = []  # visual-only tracks (drawn grippers)

    # ------------------------------------------------------------------ time
    def sample(self, world: Any, t: float, label: str | None = None, force: bool = False) -> bool:
        """Note the time ``t`` (s) and the component ``label``; take a sample of ``world`` (a
        ``tooluse.core.sim.World``) when ``1 / rate_hz`` has passed since the last one (or ``force``).
        Times from a new world (a later phase) continue after the last: pass the phase's own clock,
        :meth:`new_phase` shifts it. Returns whether a sample was taken."""
        t = float(t) + self._t_offset
        if label is not None:
            if self._spans and self._spans[-1][0] == label:
                self._spans[-1][2] = t
            else:
                start = self._spans[-1][2] if self._spans else 0.0
                self._spans.append([label, start, t])
        due = self.rate_hz is None or not self.times or t >= self._last_t + 1.0 / self.rate_hz - 1e-9
        if not (due or force) or (self.times and t < self.times[-1]):
            return False
        self._last_t = t
        self.times.append(t)
        self._capture(world, len(self.times) - 1)
        return True

    def new_phase(self) -> None:
        """Continue the timeline after the last sample (the next world's clock starts at 0 again)."""
        if self.times:
            self._t_offset = self.times[-1] + (1.0 / self.rate_hz if self.rate_hz else 1e-3)

    def _capture(self, world: Any, k: int) -> None:
        c = world.client
        names = {b: n for n, b in getattr(world, "bodies", {}).items()}
        known = getattr(world, "visual_meshes", None)
        if not any(x is c for x in self._clients):
            self._clients.append(c)
        cid = id(c)
        for i in range(c.getNumBodies()):
            body = c.getBodyUniqueId(i)
            nj = c.getNumJoints(body)
            if (cid, body, -1) not in self._tracks:
                self._add_body(c, body, names.get(body, f"body{body}"), nj, k, known)
            base = c.getBasePositionAndOrientation(body)
            T_com_link = _invert(c.getDynamicsInfo(body, -1)[3:5])
            self._pose(cid, body, -1, _compose(_pq7(*base), T_com_link))
            if nj:
                for j, st in enumerate(c.getLinkStates(body, list(range(nj)), computeForwardKinematics=True)):
                    self._pose(cid, body, j, _pq7(st[4], st[5]))
        for tr in self._drawn:  # drawn parts move with their link, while that link is recorded
            src = self._tracks[tr.follows]
            if src.first + len(src.poses) - 1 == k:
                while tr.first + len(tr.poses) < k:
                    tr.poses.append(tr.poses[-1])
                tr.poses.append(src.poses[-1])
        if self.record_contacts:
            for pt in c.getContactPoints():
                if pt[9] > 1e-6:  # pt[10:14]: the two lateral friction forces (N) and their unit directions
                    lateral = pt[10] * np.asarray(pt[11], dtype=float) + pt[12] * np.asarray(pt[13], dtype=float)
                    self._contacts.append((k, list(pt[6]), list(pt[7]), float(pt[9]), lateral.tolist()))

    def _add_body(self, c: Any, body: int, name: str, nj: int, k: int, known: Any) -> None:
        by_link: dict[int, list[MeshPart]] = {j: [] for j in range(-1, nj)}
        for shape in c.getVisualShapeData(body):
            part = shape_mesh(c, body, shape, known)
            if part is not None and shape[1] in by_link:
                by_link[shape[1]].append(part)
        for j in range(-1, nj):
            link = "base" if j == -1 else c.getJointInfo(body, j)[12].decode()
            label = name if j == -1 and nj == 0 else f"{name}/{link}"
            self._tracks[(id(c), body, j)] = _Track(label, by_link[j], k)

    def _pose(self, cid: int, body: int, link: int, pose: list[float]) -> None:
        tr = self._tracks[(cid, body, link)]
        k = len(self.times) - 1
        while tr.first + len(tr.poses) < k:  # a body that was not seen at some samples: hold its pose
            tr.poses.append(tr.poses[-1])
        tr.poses.append(pose)

    def draw_gripper(self, world: Any, robot_body: int, flange_link: int, tool_body: int,
                     name: str = "gripper (drawn, not simulated)") -> bool:
        """Draw a parallel gripper at the flange link ``flange_link`` of ``robot_body``, its fingers
        closed on ``tool_body`` where the tool meets the flange (:func:`~._drawn.parallel_gripper`),
        moving with the flange from the last sample on. It is a picture only (``visual_only`` in the
        recording): the physics holds the tool by a friction constraint, with no finger bodies.
        Call it after a sample that saw both bodies; returns whether it was drawn."""
        from ._drawn import parallel_gripper

        cid = id(world.client)
        flange, tool = self._tracks.get((cid, robot_body, flange_link)), self._tracks.get((cid, tool_body, -1))
        k = len(self.times) - 1
        if flange is None or tool is None or not flange.poses or not tool.poses or k < 0:
            return False
        T_world_flange, T_world_tool = _matrix(flange.poses[-1]), _matrix(tool.poses[-1])
        T_flange_tool = np.linalg.inv(T_world_flange) @ T_world_tool
        verts = [(T_flange_tool[:3, :3] @ part.vertices.array().T).T + T_flange_tool[:3, 3] for part in tool.parts]
        parts = parallel_gripper(np.vstack(verts) if verts else np.zeros((0, 3)))
        tr = _Track(name, parts, k, follows=(cid, robot_body, flange_link))
        tr.poses.append(flange.poses[-1])
        self._drawn.append(tr)
        return True

    # ------------------------------------------------------------------ things to show
    def line(self, name: str, kind: str, points: Any, rgba: tuple[float, float, float, float] | None = None) -> None:
        """A polyline (N, 3) in the world frame; ``kind`` picks the colour (:data:`KIND_COLOURS`)."""
        P = np.asarray(points, dtype=float).reshape(-1, 3)
        P = P[np.all(np.isfinite(P), axis=1)]
        if len(P) >= 2:
            self._lines.append(Polyline(name=name, kind=kind, points=Blob.of(P),
                                        rgba=rgba or KIND_COLOURS.get(kind, (1.0, 0.0, 1.0, 1.0))))

    def marker(self, name: str, kind: str, T_world_marker: np.ndarray, size_m: float = 0.05) -> None:
        """A frame drawn as axes at ``T_world_marker`` (4, 4)."""
        self._markers.append(Marker(name=name, kind=kind, pose=_mat(T_world_marker), size_m=size_m))

    def goal(self, shapes: Iterable[Any]) -> None:
        """The goal geometry of a task (``Task.goal_geometry(config)``: :class:`~tooluse.core.interfaces.GoalShape`)."""
        for i, g in enumerate(shapes or []):
            name = f"goal/{g.name or i}"
            if g.pose is not None:
                self.marker(name, "goal", g.pose, g.size_m)
            if g.points is not None:
                P = np.asarray(g.points, dtype=float).reshape(-1, 3)
                if g.kind == "region" and len(P) >= 3:
                    P = np.vstack([P, P[:1]])
                self.line(name, "goal", P)

    def image(self, name: str, t: float, rgb: np.ndarray) -> None:
        """A camera image (H, W, 3) uint8 taken at time ``t`` (s, the phase's clock)."""
        import base64
        import io

        from PIL import Image as PILImage

        buf = io.BytesIO()
        PILImage.fromarray(np.asarray(rgb, dtype=np.uint8)[..., :3]).save(buf, format="PNG")
        self._images.append(Image(name=name, t=float(t) + self._t_offset, png=base64.b64encode(buf.getvalue()).decode()))

    def cloud(self, name: str, t: float, points: np.ndarray, colors: np.ndarray | None = None,
              max_points: int = 20000) -> None:
        """A point cloud (N, 3) in the world frame seen at time ``t``; thinned to ``max_points``."""
        P = np.asarray(points, dtype=float).reshape(-1, 3)
        keep = np.all(np.isfinite(P), axis=1)
        P = P[keep]
        C = None if colors is None else np.asarray(colors).reshape(-1, 3)[keep]
        if len(P) > max_points:
            idx = np.linspace(0, len(P) - 1, max_points).astype(int)
            P, C = P[idx], (None if C is None else C[idx])
        self._clouds.append(Cloud(name=name, t=float(t) + self._t_offset, points=Blob.of(P),
                                  colors=None if C is None else Blob.of(C, "uint8")))

    # ------------------------------------------------------------------ result
    def recording(self) -> Recording:
        """The recording so far."""
        times = np.asarray(self.times or [0.0], dtype=float)
        bodies = []
        for tr in [*self._tracks.values(), *self._drawn]:
            P = np.asarray(tr.poses, dtype=float)
            last = tr.first + len(P) - 1
            if len(P) and np.allclose(P, P[:1], atol=1e-6):  # a body that did not move: one pose
                P = P[:1]
            if len(P):
                bodies.append(BodyTrack(name=tr.name, parts=tr.parts, first=tr.first, poses=Blob.of(P),
                                        last=last if last < len(times) - 1 else None, visual_only=tr.follows is not None))
        contacts = None
        if self._contacts:
            fr, pos, nrm, f, lat = zip(*self._contacts)
            contacts = Contacts(frame=Blob.of(fr, "int32"), position=Blob.of(pos), normal=Blob.of(nrm), force=Blob.of(f),
                                friction=Blob.of(lat))
        spans = [Span(label=s[0], t0=s[1], t1=s[2]) for s in self._spans]
        figures = {k: (float(v) if isinstance(v, (np.floating, np.integer)) and not isinstance(v, bool) else v)
                   for k, v in self.figures.items()}
        figures = {k: (None if isinstance(v, float) and not np.isfinite(v) else v) for k, v in figures.items()
                   if v is None or isinstance(v, (bool, int, float, str))}
        return Recording(kind=self.kind, title=self.title, rate_hz=self.rate_hz or 240.0, times=Blob.of(times),
                         spans=spans, figures=figures, bodies=bodies, lines=self._lines, markers=self._markers,
                         contacts=contacts, images=self._images, clouds=self._clouds)

    def save(self, path: str | Path) -> Path:
        """Write the recording to ``path`` (:func:`~._document.save_recording`)."""
        from ._document import save_recording

        return save_recording(self.recording(), path)


__all__ = ["KIND_COLOURS", "Recorder", "shape_mesh"]
