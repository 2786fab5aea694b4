"""stir: stir two kinds of tracer beads in a bowl with a spatula until they mix (non-pose-based, periodic).

Scene: a fixed bowl (5.5 cm inner radius, 5 cm high, a triangle mesh) with 50 tracer beads (5 mm
radius, 4 g) in one layer on its floor, red on the bowl's -x half and blue on its +x half. The
spatula is a 7 cm handle with a 3 cm wide blade, held upright. Demonstrations stir one circle of
3 cm radius with the blade's tip 3 mm above the floor, so it runs through the beads (the spatula
translates, its orientation kept), entering at any angle (the contact class is a range about the
bowl's axis); trials ask for 2 or 3 circles.

Mixing index (:func:`mixing_index`): the mean share of a bead's 4 nearest beads that are of the
other colour, over the share expected if the colours were shuffled at random over the same
positions: about 0.25 for the sorted start, 0.93 +- 0.07 for random shuffles of that layout, 0
for two separate heaps. It reads the beads where they end, so stirring that only carries them
round together (a solid turn) does not count. Threshold :data:`MIX_SUCCESS` = 0.6: at least half
way from the sorted start to a random arrangement ((0.6 - 0.25) / (0.93 - 0.25) = 0.51).

Metric: the share (%) of the functional part with the spatula's tip inside the bowl, below the
rim.

Another bowl (a substitute, ``tooluse eval --manipulandum``): :meth:`Stir.for_manipulandum` gives a
copy judging that bowl's own inside (its floor, rim and inner wall measured from its mesh,
``tooluse.core.substitution.container``): the beads are laid on its floor (the same grid, those that
fit), and the tip, the beads and the circles are judged against its inside and about its axis, with
the same thresholds. Success: 100 % inside, the circles made within 0.2 of those asked, every bead still in the
bowl and the mixing index at least 0.6. Details: circles, mixing index, beads in the bowl, mean
bead displacement (cm).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import trimesh

from tooluse.core import se3
from tooluse.core.documents import Demonstrations, Pose, TaskConfig, TaskParams
from tooluse.core.hookspecs import hookimpl
from tooluse.core.interfaces import TrialResult

from ._common import Part, TaskBase, ToolModel, Rx, Rz, Tr, flange_box, grasp, noisy_demo, sample_xy

BOWL_R_IN = 0.055
BOWL_WALL = 0.005
BOWL_H = 0.05
BOWL_FLOOR = 0.005
STIR_R = 0.03
HANDLE_M = 0.07
BLADE = (0.03, 0.004, 0.035)
TIP_Z = HANDLE_M + BLADE[2]
#: the tip stays this far above the bowl's floor
TIP_CLEARANCE = 0.003
TRACERS = 50
TRACER_R = 0.005
#: neighbours per bead in the mixing index
MIX_K = 4
#: success: the circles made within this of the circles asked, and the beads this mixed
CIRCLES_TOL = 0.2
MIX_SUCCESS = 0.6

SPATULA = ToolModel("spatula", (
    Part("cylinder", (0.006, HANDLE_M), Tr(0, 0, HANDLE_M / 2), (0.5, 0.3, 0.15, 1.0)),
    Part("box", BLADE, Tr(0, 0, HANDLE_M + BLADE[2] / 2), (0.9, 0.9, 0.9, 1.0)),
), mass=0.08, friction=0.3)


def bowl_mesh() -> trimesh.Trimesh:
    """The bowl: a revolved wall and floor, its frame at the centre of its base."""
    prof = [(0, 0), (BOWL_R_IN + BOWL_WALL, 0), (BOWL_R_IN + BOWL_WALL, BOWL_H), (BOWL_R_IN, BOWL_H),
            (BOWL_R_IN, BOWL_FLOOR), (0, BOWL_FLOOR)]
    return trimesh.creation.revolve(np.array(prof), sections=40)


def _tool_at(T_bowl: np.ndarray, entry: float, angle: float) -> np.ndarray:
    """``T_world_tool`` at ``angle`` on the stirring circle for a stir entering at ``entry`` (bowl
    frame): the spatula keeps the orientation it entered with (blade radial there, tool z down)
    and only its position circles, as a hand stirring does (the wrist does not turn over)."""
    p = (Rz(angle) @ Tr(STIR_R, 0.0, BOWL_FLOOR + TIP_CLEARANCE + TIP_Z))[:3, 3]
    return T_bowl @ se3.transform_from((Rz(entry) @ Rx(np.pi))[:3, :3], p)


def tracer_layout() -> np.ndarray:
    """(TRACERS, 2) bead centres on the bowl's floor (bowl frame): a hexagonal grid 11 mm apart,
    the TRACERS points nearest the centre (all within 4.6 cm: a gap to the wall)."""
    d = 2 * TRACER_R + 0.001
    g = [(d * (i + 0.5 * (j % 2)), d * j * np.sqrt(3) / 2) for i in range(-8, 9) for j in range(-8, 9)]
    g = np.array(sorted(g, key=lambda q: (round(np.hypot(*q), 9), q)))
    return g[:TRACERS]


def mixing_index(xy: np.ndarray, labels: np.ndarray, k: int = MIX_K) -> float:
    """How mixed two kinds of beads are, from their positions (N, 2) and kinds (N,) 0/1: the mean
    share of each bead's ``k`` nearest beads that are of the other kind, over the share expected
    when the kinds are shuffled at random over the same positions. 0: every neighbour alike (two
    separate heaps); about 1: as mixed as random; a sorted half-and-half layer scores about 0.2
    (only the beads along the border have unlike neighbours)."""
    from scipy.spatial import cKDTree

    labels = np.asarray(labels, int)
    n = len(labels)
    _, idx = cKDTree(xy).query(xy, k + 1)
    unlike = (labels[idx[:, 1:]] != labels[:, None]).mean(axis=1)
    n1 = labels.sum()
    expected = (n1 * (n - n1) * 2 / n) / (n - 1)  # a bead's chance that another bead is unlike it
    return float(unlike.mean() / expected)


class Stir(TaskBase):
    """The stir task plugin (see the module docstring)."""

    name = "stir"
    metric = "share of the stir inside the bowl"
    unit = "%"
    higher_is_better = True
    tool_model = SPATULA
    manipulandum_name = "bowl"
    _grasps = (grasp(0.0, 0.0), grasp(0.02, 90.0, 0.005), grasp(-0.015, -120.0, -0.005))
    sim_params = {"dt": 0.05, "solver_iterations": 20, "settle_s": 0.2}
    #: the bowl judged (``tooluse.core.substitution.Container``, bowl frame); None: the task's own
    bowl: Any = None

    def container(self) -> Any:
        """The inside judged: :attr:`bowl`, or the task's own bowl's (a cylinder of :data:`BOWL_R_IN`
        from its floor to its rim)."""
        from tooluse.core.substitution import Container

        return self.bowl if self.bowl is not None else Container.cylinder(BOWL_R_IN, BOWL_FLOOR, BOWL_H)

    def for_manipulandum(self, mesh: trimesh.Trimesh) -> "Stir":
        """A copy of this task judging the bowl ``mesh`` (its frame the task's bowl frame: standing
        on z = 0, the frame a configuration's start gives) by its own inside (see the module docstring)."""
        import copy

        from tooluse.core.substitution import container

        task = copy.copy(self)
        task.bowl = container(mesh)
        return task

    def bead_layout(self) -> tuple[np.ndarray, np.ndarray]:
        """``(centres (N, 3), labels (N,))`` of the beads in the bowl frame: :func:`tracer_layout` about
        the judged bowl's axis, the beads that fit inside its wall (1 mm clear) on its floor; red (0) on
        the -x half, blue (1) on the +x half."""
        box = self.container()
        xy = tracer_layout()
        r, a = np.hypot(xy[:, 0], xy[:, 1]), np.arctan2(xy[:, 1], xy[:, 0])
        z = box.floor + TRACER_R + 0.0005
        xy = xy[r < box.wall_radius(a, z) - TRACER_R - 0.001]
        P = np.c_[xy + box.centre, np.full(len(xy), z)]
        return P, (xy[:, 0] >= 0.0).astype(int)

    def sample_config(self, rng: np.random.Generator, workspace: Any | None = None) -> TaskConfig:
        """The bowl inside ``workspace`` (x-y), any yaw; 2 or 3 circles."""
        lo, hi = flange_box(workspace, ((0.40, 0.65), (-0.2, 0.2)))
        xy = sample_xy(rng, lo, hi, 0.03)
        T = Tr(xy[0], xy[1], 0.0) @ Rz(rng.uniform(-np.pi, np.pi))
        return TaskConfig(manipulandum_start=Pose.from_matrix(T), manipulandum_goal=Pose.from_matrix(T),
                          params=TaskParams(circles=int(rng.integers(2, 4))))

    def keyframes(self, T_bowl: np.ndarray, angle: float) -> list[np.ndarray]:
        """Above the entry point, one circle in 30 degree steps, lifted out."""
        func = [_tool_at(T_bowl, angle, angle + np.deg2rad(30) * j) for j in range(13)]
        return [Tr(0, 0, 0.07) @ func[0]] + func + [Tr(0, 0, 0.07) @ func[-1]]

    def demonstrate(self, n: int = 20, seed: int = 0) -> Demonstrations:
        """``n`` one-circle stirs in bowls at varied poses, entering at varied angles."""
        rng = np.random.default_rng(seed)
        demos = []
        for _ in range(n):
            T = self.sample_config(rng).manipulandum_start.matrix()
            demos.append(noisy_demo(rng, T, T, self.keyframes(T, rng.uniform(0, 2 * np.pi))))
        return self._document(demos)

    def build_scene(self, world: Any, config: TaskConfig) -> dict[str, Any]:
        """The table, the bowl and the tracer beads on its floor (their start positions returned)."""
        import pybullet as p

        world.add_table()
        T_bowl = config.manipulandum_start.matrix()
        world.add_mesh("bowl", bowl_mesh(), T_bowl, mass=0.0, rgba=(0.3, 0.6, 0.8, 1.0))
        c = world.client
        col = c.createCollisionShape(p.GEOM_SPHERE, radius=TRACER_R)
        colours = {0: [0.9, 0.2, 0.2, 1], 1: [0.15, 0.35, 0.9, 1]}
        vis = {k: c.createVisualShape(p.GEOM_SPHERE, radius=TRACER_R, rgbaColor=v) for k, v in colours.items()}
        starts, labels = [], []
        for k, (q, lab) in enumerate(zip(*self.bead_layout())):
            lab = int(lab)
            pos = (T_bowl @ np.append(q, 1.0))[:3]
            body = c.createMultiBody(0.004, col, vis[lab], pos.tolist())
            c.changeDynamics(body, -1, lateralFriction=0.2, rollingFriction=0.001)
            world.bodies[f"tracer{k}"] = body
            starts.append(pos)
            labels.append(lab)
        return {"tracers": [f"tracer{k}" for k in range(len(starts))], "tracer_starts": np.array(starts),
                "tracer_labels": np.array(labels)}

    def manipulandum_body(self, scene: dict[str, Any]) -> tuple[str, Any]:
        """The bowl's body and its model (:func:`bowl_mesh`, bowl frame), for perception: the bowl is a
        triangle mesh pybullet cannot give back."""
        return "bowl", bowl_mesh()

    def monitor(self, world: Any, log: dict[str, Any]) -> None:
        """Per physics step of the functional part: the tip's position."""
        if log["component"] == "functional":
            log.setdefault("tips", []).append((world.pose("tool") @ np.array([0, 0, TIP_Z, 1.0]))[:3])

    def evaluate(self, world: Any, config: TaskConfig, log: dict[str, Any]) -> TrialResult:
        """Share inside (%), circles made, the beads' mixing index; see the module docstring."""
        tips = np.array(log.get("tips", np.zeros((0, 3))))
        asked = config.params.circles or 1
        scene = log.get("scene", {})
        T_bowl = config.manipulandum_start.matrix()
        names = scene.get("tracers", [])
        ends = np.array([world.pose(n)[:3, 3] for n in names]).reshape(-1, 3)
        rel_b = (se3.inv(T_bowl) @ np.c_[ends, np.ones(len(ends))].T).T[:, :3] if len(ends) else np.zeros((0, 3))
        box = self.container()
        in_bowl = box.inside(rel_b, np.inf)
        labels = np.asarray(scene.get("tracer_labels", np.zeros(len(ends), int)))
        mix = mixing_index(rel_b[in_bowl, :2], labels[in_bowl]) if in_bowl.sum() > MIX_K + 1 else 0.0
        starts = scene.get("tracer_starts", ends)
        disp = float(np.linalg.norm((ends - starts)[:, :2], axis=1).mean() * 100) if len(ends) else 0.0
        base = {"circles_asked": float(asked), "mixing_index": mix, "beads_in_bowl": float(in_bowl.sum()),
                "tracer_displacement_cm": disp}
        if len(tips) == 0:
            return TrialResult(0.0, False, True, {**base, "circles": 0.0})
        rel = (se3.inv(T_bowl) @ np.c_[tips, np.ones(len(tips))].T).T[:, :3]
        inside = box.inside(rel, 0.002)
        share = 100.0 * float(inside.mean())
        d = rel[:, :2] - box.centre  # about the bowl's axis
        r = np.hypot(d[:, 0], d[:, 1])
        ang = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
        circles = float(abs(ang[-1] - ang[0]) / (2 * np.pi)) if (r > 0.005).all() else 0.0
        ok = (share >= 100.0 - 1e-9 and abs(circles - asked) <= CIRCLES_TOL and mix >= MIX_SUCCESS
              and in_bowl.all())
        return TrialResult(share, bool(ok), True, {**base, "circles": circles})


TASK = Stir()


@hookimpl
def tooluse_tasks() -> list[Any]:
    """The stir task."""
    return [TASK]
