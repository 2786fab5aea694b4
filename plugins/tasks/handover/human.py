"""The receiver as a person: a trunk, a shoulder girdle and a right arm with human segment lengths and
joint limits, their posture score (RULA), and the handle of a tool found from the tool's shape alone.

Anthropometry. Segment lengths are Winter's ratios to stature H (D. A. Winter, *Biomechanics and
Motor Control of Human Movement*, 4th ed., 2009, figure 4.1 / table 4.1): hip (greater trochanter)
height 0.530 H, shoulder height 0.818 H, shoulder width 0.259 H, upper arm 0.186 H, forearm
0.146 H, hand 0.108 H; H = 1.75 m (a stature near the adult median). The trunk is one segment from
the hips to the shoulder line (0.288 H); the clavicle one segment from the midline to the shoulder
(half the shoulder width). The grip centre is 0.4 of the hand's length from the wrist (a choice).

Joint limits (degrees) are the American Academy of Orthopaedic Surgeons' average ranges of motion
(*Joint Motion: Method of Measuring and Recording*, AAOS 1965; reprinted in Greene and Heckman,
*The Clinical Measurement of Joint Motion*, AAOS 1994): thoracolumbar flexion 80 / extension 25,
lateral bending 35, rotation 45 (the trunk bends at one joint at the hips: hip flexion and the spine
lumped, our simplification); shoulder flexion 180 / extension 60, abduction 180 (adduction to 30
across the body, our choice), internal rotation 70 / external 90, elbow flexion 150, pronation 80 /
supination 80, wrist flexion 80 / extension 70, radial deviation 20 / ulnar 30. The shoulder
girdle (the sternoclavicular joint) from D. A. Neumann, *Kinesiology of the Musculoskeletal
System*, 2nd ed., 2010, chapter 5: elevation 45 / depression 10, protraction 15 / retraction 15.

The person is a URDF (written once per process into a temporary folder) loaded as a
:class:`tooluse.core.robot.UrdfRobot`, so the core's IK, candidate choice and physics runner drive
it like any robot. Frames: the base is the midpoint between the hips with x forward (the person's
anterior), y to the person's left, z up; at zero the person stands upright, the right arm hanging
along -z, palm facing the body's midline (+y). The flange ``grip`` is the centre of a power grip:
z along the held handle (the thumb's side), x the palm's normal, y towards the wrist. Only the arm
has collision shapes (the trunk is drawn, not collided: a person keeps it clear of the table).

RULA (McAtamney and Corlett, *Applied Ergonomics* 24(2), 1993): group A (upper arm relative to the
trunk, +1 with the shoulder raised; lower arm; wrist; wrist twist) with the published table A;
group B from the trunk (upright 1, flexed up to 20 degrees 2, 20-60 3, beyond 4; +1 twisted, +1
side-bent, each beyond 10 degrees, our threshold), the neck 1 (not modelled) and the legs 1
(standing evenly) with table B; no muscle-use or force scores (a light tool, not held static); the
grand score from table C. The grand score runs 1 (acceptable) to 7.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from tooluse.core import se3
from tooluse.core.robot import UrdfRobot
from tooluse.core.sim import Gripper

__all__ = ["STATURE_M", "SEGMENTS", "LIMITS_DEG", "receiver_arm", "rula", "Rula", "Handle", "find_handle",
           "shoulder_position", "hip_position", "TABLE_HEIGHT_M", "J", "DOF", "trunk_score", "axis_symmetries",
           "symmetric_turns", "LEAN_PLAY_DEG", "POWER_GRIP"]

STATURE_M = 1.75
#: Winter's segment-length ratios (fractions of stature)
WINTER = {"upper_arm": 0.186, "forearm": 0.146, "hand": 0.108, "shoulder_height": 0.818, "shoulder_width": 0.259,
          "hip_height": 0.530}
SEGMENTS = {k: v * STATURE_M for k, v in WINTER.items()}
SEGMENTS["trunk"] = SEGMENTS["shoulder_height"] - SEGMENTS["hip_height"]
SEGMENTS["clavicle"] = SEGMENTS["shoulder_width"] / 2
GRIP_FRACTION = 0.4
#: the table top above the floor (m): the world's z = 0 is the table top. An ordinary table, 0.74 m
#: (the fixed height of EN 527-1 work tables); the person stands at it and bends the trunk to reach
TABLE_HEIGHT_M = 0.74
#: joint order, axes (parent frame at zero), limits (degrees: AAOS averages; the girdle after Neumann)
JOINTS = (
    ("trunk_flexion", (0, 1, 0), (-25, 80)),          # + forward
    ("trunk_side_bend", (1, 0, 0), (-35, 35)),        # + to the right
    ("trunk_rotation", (0, 0, 1), (-45, 45)),         # + to the left
    ("girdle_elevation", (-1, 0, 0), (-10, 45)),      # + the right shoulder raised
    ("girdle_protraction", (0, 0, 1), (-15, 15)),     # + the right shoulder forward
    ("shoulder_flexion", (0, -1, 0), (-60, 180)),
    ("shoulder_abduction", (-1, 0, 0), (-30, 180)),
    ("shoulder_rotation", (0, 0, 1), (-90, 70)),      # + internal
    ("elbow_flexion", (0, -1, 0), (0, 150)),
    ("forearm_pronation", (0, 0, 1), (-80, 80)),
    ("wrist_flexion", (1, 0, 0), (-70, 80)),          # + flexion (towards the palm)
    ("wrist_deviation", (0, -1, 0), (-30, 20)),       # + radial (towards the thumb)
)
LIMITS_DEG = {name: lim for name, _, lim in JOINTS}
#: index of each joint in q
J = {name: i for i, (name, _, _) in enumerate(JOINTS)}
#: the joints of the trunk (the RULA trunk), of the girdle and trunk (what moves the shoulder), of the arm
TRUNK, TO_SHOULDER, ARM = slice(0, 3), slice(0, 5), slice(5, 12)
DOF = len(JOINTS)
#: the grip frame in the hand link (see the module docstring)
R_HAND_GRIP = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


#: the closed hand (m): its breadth along the handle (about an adult's hand breadth, a choice), its depth
#: across the handle, and how far the curled fingers reach past the handle's axis
FIST_BREADTH_M = 0.08
FIST_DEPTH_M = 0.06
FIST_BEYOND_M = 0.03
#: the person's hand holding the tool in the task's physics: a power grip's friction hold (the core's
#: :class:`~tooluse.core.sim.Gripper` model: the tool held up to a force and a torque, slipping beyond).
#: Not a robot gripper's (the Robotiq 2F-85's 141 N and 0.94 N m let the screwdriver turn 12 degrees
#: in the hand at the knock, measured). A working grip, not a maximal one: 150 N, about half the mean
#: maximal grip of women aged 20-29 and 28 % of men's (312 and 538 N: 70 and 121 lb, right hand,
#: Mathiowetz et al., *Arch. Phys. Med. Rehabil.* 66, 1985); skin on a dry smooth handle at a
#: friction of 0.5 (a choice at the low end of what is usually quoted); palm and fingers as two
#: opposed pads of 2.5 cm radius over the 8 cm of the hand's breadth (a choice): 150 N, 2.5 N m.
POWER_GRIP = Gripper("a person's power grip", grip_force_n=150.0, friction=0.5, fingers=2, pad_radius_m=0.025,
                     source="working grip 150 N (Mathiowetz et al. 1985 maximal grip norms: women 20-29 312 N, "
                            "men 538 N); friction 0.5 and 2.5 cm pads: choices")
#: the radius (m) of the ball at each joint-only link (see :func:`_urdf_text`)
JOINT_BALL_M = 0.05
LIMB_BALL_M = {"forearm_f": 0.035, "hand_f": 0.03}


#: body mass (kg) for the segment masses: Winter's fractions of it (table 4.1) for the trunk (0.497, shared
#: by the trunk's three joint links), upper arm 0.028, forearm 0.016, hand 0.006
BODY_MASS_KG = 70.0
#: the links' masses (kg); the girdle's and shoulder's joint links 2 kg each, heavier than the clavicle and
#: scapula are: a numerical choice, as pybullet's iterative solver (the task's 20-30 iterations) leaves a
#: light link between heavy ones behind its motor (2.3 degrees of girdle protraction, 15 mm at the hand,
#: with 0.5 kg links; 0.3 degrees, 2 mm with these)
LINK_MASS_KG = {**{k: 0.497 * BODY_MASS_KG / 3 for k in ("trunk_f", "trunk_s", "trunk_r")},
                **{k: 2.0 for k in ("girdle_e", "shoulder", "shoulder_a", "shoulder_b")},
                "upper_arm_r": 0.028 * BODY_MASS_KG, "forearm_p": 0.016 * BODY_MASS_KG, "hand_d": 0.006 * BODY_MASS_KG}


def _urdf_text(limits: tuple[tuple[float, float], ...] | None = None) -> str:
    ua, fa, hd = SEGMENTS["upper_arm"], SEGMENTS["forearm"], SEGMENTS["hand"]
    tr, cl = SEGMENTS["trunk"], SEGMENTS["clavicle"]
    # joint origins in the parent link: the trunk joints at the hips, the girdle at the top of the trunk
    # (the midline, shoulder height), the shoulder at the clavicle's end, then the arm as before
    offsets = [(0, 0, 0), (0, 0, 0), (0, 0, 0), (0, 0, tr), (0, 0, 0), (0, -cl, 0), (0, 0, 0), (0, 0, 0),
               (0, 0, -ua), (0, 0, 0), (0, 0, -fa), (0, 0, 0)]
    shapes = {"upper_arm_r": (0.045, ua), "forearm_p": (0.035, fa)}
    # the hand closed around a handle: a fist from the wrist to the curled fingers past the handle
    fist_z = GRIP_FRACTION * hd + FIST_BEYOND_M
    fist = (f'<origin xyz="0 0 {-fist_z / 2:.4f}"/><geometry><box size="{FIST_BREADTH_M:.4f} {FIST_DEPTH_M:.4f} '
            f'{fist_z:.4f}"/></geometry>')
    drawn = {"trunk_r": (0.12, -tr)}   # drawn only (see the module docstring)
    links = ["pelvis", "trunk_f", "trunk_s", "trunk_r", "girdle_e", "shoulder", "shoulder_a", "shoulder_b", "upper_arm_r", "forearm_f", "forearm_p", "hand_f", "hand_d"]
    out = ['<?xml version="1.0"?>', "<!-- a person: trunk, shoulder girdle and right arm; Winter's segment lengths"
           " (H = %.2f m), AAOS / Neumann joint limits; written by tooluse.plugins.tasks.handover.human -->" % STATURE_M,
           '<robot name="receiver">', '  <material name="skin"><color rgba="0.87 0.72 0.6 1"/></material>',
           '  <material name="shirt"><color rgba="0.3 0.45 0.7 1"/></material>']

    def link(name: str) -> str:
        body = (f'<inertial><mass value="{LINK_MASS_KG.get(name, 0.5)}"/>'
                '<inertia ixx="0.002" iyy="0.002" izz="0.002" ixy="0" ixz="0" iyz="0"/></inertial>')
        if name in shapes:
            r, length = shapes[name]
            geo = f'<origin xyz="0 0 {-length / 2:.4f}"/><geometry><cylinder radius="{r}" length="{length:.4f}"/></geometry>'
            body += f"<visual>{geo}<material name=\"skin\"/></visual><collision>{geo}</collision>"
        if name in drawn:
            r, length = drawn[name]
            geo = f'<origin xyz="0 0 {-length / 2:.4f}"/><geometry><cylinder radius="{r}" length="{abs(length):.4f}"/></geometry>'
            body += f"<visual>{geo}<material name=\"shirt\"/></visual>"
        if name == "hand_d":
            body += f"<visual>{fist}<material name=\"skin\"/></visual><collision>{fist}</collision>"
        elif name not in shapes and name not in ("grip", "pelvis"):   # not the fixed frames
            # pybullet takes a link's inertia from its collision shape: a joint's small ball inside the
            # body, so the links between coincident joints are not near-massless (unstable motors)
            body += f'<collision><geometry><sphere radius="{LIMB_BALL_M.get(name, JOINT_BALL_M)}"/></geometry></collision>'
        return f'  <link name="{name}">{body}</link>'

    out += [link(n) for n in links]
    lims = limits or tuple(lim for _, _, lim in JOINTS)
    for (name, axis, _), (lo, hi), parent, child, off in zip(JOINTS, lims, links[:-1], links[1:], offsets):
        out.append(f'  <joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
                   f'<origin xyz="{off[0]} {off[1]:.6f} {off[2]:.6f}"/><axis xyz="{axis[0]} {axis[1]} {axis[2]}"/>'
                   f'<limit lower="{np.deg2rad(lo):.8f}" upper="{np.deg2rad(hi):.8f}" effort="20" velocity="3.0"/></joint>')
    rpy = Rotation.from_matrix(R_HAND_GRIP).as_euler("xyz")
    out.append(link("grip"))
    out.append(f'  <joint name="grip_fixed" type="fixed"><parent link="hand_d"/><child link="grip"/>'
               f'<origin xyz="0 0 {-GRIP_FRACTION * hd:.4f}" rpy="{rpy[0]:.6f} {rpy[1]:.6f} {rpy[2]:.6f}"/></joint>')
    out.append("</robot>")
    return "\n".join(out) + "\n"


@lru_cache(maxsize=64)
def _urdf_path(limits: tuple[tuple[float, float], ...] | None = None) -> Path:
    folder = Path(tempfile.mkdtemp(prefix="tooluse-receiver-"))
    path = folder / "receiver.urdf"
    path.write_text(_urdf_text(limits))
    return path


#: the person's hips behind the handover point (m, along the line from the robot) and the right
#: shoulder's offset from the handover point towards the midline
STAND_BACK_M = 0.40
SHOULDER_INWARD_M = 0.10


def hip_position(handover: np.ndarray) -> np.ndarray:
    """The midpoint of the receiver's hips (3,) world: standing across the table (+x) facing the robot,
    the handover point :data:`STAND_BACK_M` in front and :data:`SHOULDER_INWARD_M` inside the right
    shoulder."""
    p = np.asarray(handover, dtype=float)
    return np.array([p[0] + STAND_BACK_M, p[1] + SHOULDER_INWARD_M - SEGMENTS["clavicle"],
                     SEGMENTS["hip_height"] - TABLE_HEIGHT_M])


def shoulder_position(handover: np.ndarray) -> np.ndarray:
    """The receiver's right shoulder (3,) world, standing upright (see :func:`hip_position`)."""
    h = hip_position(handover)
    return np.array([h[0], h[1] + SEGMENTS["clavicle"], h[2] + SEGMENTS["trunk"]])


#: a relaxed posture: standing upright, upper arm 30 degrees forward, elbow at 90, forearm mid-range
NEUTRAL_DEG = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 30.0, 10.0, 0.0, 90.0, 0.0, 0.0, 0.0])


#: while doing a task the person holds the trunk and girdle within this (degrees) of the lean they chose
LEAN_PLAY_DEG = 4.0


def receiver_arm(handover: np.ndarray, lean: np.ndarray | None = None) -> UrdfRobot:
    """The receiver (trunk, girdle and right arm) as a robot, its base (the hips) placed for the
    handover point. With ``lean`` (5,) (rad: the trunk's and girdle's joints) the person holds that
    lean: those joints' ranges shrink to :data:`LEAN_PLAY_DEG` about it (within their own ranges),
    so the work is done by the arm, as a person leans over a table and then works with the arm."""
    R_world_base = se3.so3_exp([0.0, 0.0, np.pi])   # the person faces -x (the robot)
    T = se3.transform_from(R_world_base, hip_position(handover))
    limits = None
    home = np.deg2rad(NEUTRAL_DEG)
    if lean is not None:
        lean_deg = np.degrees(np.asarray(lean, dtype=float).reshape(5))
        lims = []
        for k, (_, _, (lo, hi)) in enumerate(JOINTS):
            if k < 5:
                c = float(np.clip(lean_deg[k], lo + LEAN_PLAY_DEG, hi - LEAN_PLAY_DEG))
                lims.append((round(c - LEAN_PLAY_DEG, 3), round(c + LEAN_PLAY_DEG, 3)))
            else:
                lims.append((lo, hi))
        limits = tuple(lims)
        home = np.r_[np.deg2rad([0.5 * (a + b) for a, b in lims[:5]]), home[5:]]
    return UrdfRobot(_urdf_path(limits), "grip", name="receiver", T_world_base=T, home=home,
                     source="a person: trunk, shoulder girdle, right arm (Winter's segment ratios, AAOS ranges of motion)")


# ----------------------------------------------------------------------------- RULA

#: RULA table A: [upper arm 1-6][lower arm 1-3][wrist 1-4][twist 1-2]
TABLE_A = np.array([
    [[1, 2, 2, 2, 2, 3, 3, 3], [2, 2, 2, 2, 3, 3, 3, 3], [2, 3, 3, 3, 3, 3, 4, 4]],
    [[2, 3, 3, 3, 3, 4, 4, 4], [3, 3, 3, 3, 3, 4, 4, 4], [3, 4, 4, 4, 4, 4, 5, 5]],
    [[3, 3, 4, 4, 4, 4, 5, 5], [3, 4, 4, 4, 4, 4, 5, 5], [4, 4, 4, 4, 4, 5, 5, 5]],
    [[4, 4, 4, 4, 4, 5, 5, 5], [4, 4, 4, 4, 4, 5, 5, 5], [4, 4, 4, 5, 5, 5, 6, 6]],
    [[5, 5, 5, 5, 5, 6, 6, 7], [5, 6, 6, 6, 6, 7, 7, 7], [6, 6, 6, 7, 7, 7, 7, 8]],
    [[7, 7, 7, 7, 7, 8, 8, 9], [8, 8, 8, 8, 8, 9, 9, 9], [9, 9, 9, 9, 9, 9, 9, 9]],
]).reshape(6, 3, 4, 2)
#: RULA table B, the row of neck score 1 with legs score 1 (supported, even): trunk score 1-6
TABLE_B_NECK1_LEGS1 = (1, 2, 3, 5, 6, 7)
#: RULA table C: [group A score 1-8+][group B score 1-7+]
TABLE_C = np.array([
    [1, 2, 3, 3, 4, 5, 5],
    [2, 2, 3, 4, 4, 5, 5],
    [3, 3, 3, 4, 4, 5, 6],
    [3, 3, 3, 4, 5, 6, 6],
    [4, 4, 4, 5, 6, 7, 7],
    [4, 4, 5, 6, 6, 7, 7],
    [5, 5, 6, 6, 7, 7, 7],
    [5, 5, 6, 7, 7, 7, 7],
])
#: the column of table C for group B score 1 (standing upright)
TABLE_C_B1 = tuple(int(x) for x in TABLE_C[:, 0])
#: beyond this (degrees) the trunk counts as twisted / side-bent and the shoulder as raised (RULA's +1s)
TWIST_DEG = 10.0
RAISED_DEG = 10.0


@dataclass(frozen=True)
class Rula:
    """A RULA assessment of the right arm and trunk: the part scores, groups A and B and the grand score."""

    upper_arm: int
    lower_arm: int
    wrist: int
    twist: int
    score_a: int
    grand: int
    trunk: int = 1
    score_b: int = 1

    def as_dict(self) -> dict[str, int]:
        """All scores as a dict."""
        return dict(self.__dict__)


def _rotation_of(robot: UrdfRobot, q: np.ndarray, upto: int) -> np.ndarray:
    """The rotation (3, 3) the first ``upto`` joints at ``q`` apply (base frame): the product of their
    exponentials, as FK with the later joints at zero over FK at zero."""
    z = np.zeros(robot.dof)
    z[:upto] = q[:upto]
    return (robot.fk(z) @ se3.inv(robot.fk(np.zeros(robot.dof))))[:3, :3]


def trunk_score(q: np.ndarray) -> int:
    """RULA's trunk score for joints ``q`` (12,) of the receiver (see the module docstring)."""
    deg = np.degrees(np.asarray(q, dtype=float))
    flex = deg[J["trunk_flexion"]]
    t = 1 if flex < 5.0 else (2 if flex <= 20.0 else (3 if flex <= 60.0 else 4))
    t += int(abs(deg[J["trunk_rotation"]]) > TWIST_DEG) + int(abs(deg[J["trunk_side_bend"]]) > TWIST_DEG)
    return int(np.clip(t, 1, 6))


def rula(robot: UrdfRobot, q: np.ndarray) -> Rula:
    """RULA for the receiver at joints ``q`` (12,) (see the module docstring)."""
    q = np.asarray(q, dtype=float)
    deg = np.degrees(q)
    # the upper arm's direction in the trunk's frame, from the kinematics, not the joint values
    R_trunk = _rotation_of(robot, q, TRUNK.stop)
    u = R_trunk.T @ _rotation_of(robot, q, J["shoulder_rotation"] + 1) @ np.array([0.0, 0.0, -1.0])
    flex = np.degrees(np.arctan2(u[0], -u[2]))           # forward in the sagittal plane
    abd = np.degrees(np.arctan2(-u[1], np.hypot(u[0], u[2])))   # out to the right side
    if flex < -20:
        ua = 2
    elif flex <= 20:
        ua = 1
    elif flex <= 45:
        ua = 2
    elif flex <= 90:
        ua = 3
    else:
        ua = 4
    ua += int(abd > 20.0) + int(deg[J["girdle_elevation"]] > RAISED_DEG)
    ua = int(np.clip(ua, 1, 6))
    elbow_deg = deg[J["elbow_flexion"]]
    la = 1 if 60.0 <= elbow_deg <= 100.0 else 2
    hand = R_trunk.T @ robot.fk(q)[:3, 3]   # the hips are on the trunk's axis: y is across from the midline
    la += int(hand[1] > 0.0 or hand[1] < -(SEGMENTS["clavicle"] + 0.20))   # across the midline, or out to the side
    la = int(np.clip(la, 1, 3))
    fe = deg[J["wrist_flexion"]]
    wr = 1 if abs(fe) < 1.0 else (2 if abs(fe) <= 15.0 else 3)
    wr += int(abs(deg[J["wrist_deviation"]]) > 10.0)
    wr = int(np.clip(wr, 1, 4))
    tw = 2 if abs(deg[J["forearm_pronation"]]) > 0.75 * 80.0 else 1
    a = int(TABLE_A[ua - 1, la - 1, wr - 1, tw - 1])
    t = trunk_score(q)
    b = int(TABLE_B_NECK1_LEGS1[t - 1])
    return Rula(ua, la, wr, tw, a, int(TABLE_C[min(a, 8) - 1, min(b, 7) - 1]), t, b)


# ----------------------------------------------------------------------------- the handle, from shape

@dataclass(frozen=True)
class Handle:
    """The handle found from a tool's shape: its span ``[s_lo, s_hi]`` and centre along the primary
    axis (m, box frame), its cross-section (m) and the segments the profile was cut into."""

    s_lo: float
    s_hi: float
    width_m: float
    segments: tuple[tuple[float, float, float], ...]

    @property
    def s_mid(self) -> float:
        """The handle's middle (m, box frame)."""
        return 0.5 * (self.s_lo + self.s_hi)


#: profile bins along the primary axis (m); a new segment where the cross-section changes by this factor
BIN_M = 0.005
CHANGE = 1.35
#: a handle is at least this long and its cross-section within these bounds (m)
MIN_HANDLE_M = 0.06
HANDLE_WIDTH_M = (0.004, 0.05)


def find_handle(mesh, samples: int = 6000) -> Handle:  # noqa: ANN001 - trimesh.Trimesh
    """Segment the tool along its primary axis by its cross-section and take the handle: among the
    segments at least :data:`MIN_HANDLE_M` long whose cross-section a hand can close around, the one
    with most graspable surface (length times mean cross-section). Uses the mesh only."""
    import trimesh

    from .configure import primary_axis

    T_tool_box, ext = primary_axis(mesh)
    pts, _ = trimesh.sample.sample_surface(mesh, samples, seed=0)
    local = (se3.inv(T_tool_box) @ np.c_[pts, np.ones(len(pts))].T).T[:, :3]
    lo, hi = -ext[0] / 2, ext[0] / 2
    edges = np.arange(lo, hi + BIN_M, BIN_M)
    prof = []
    for a, b in zip(edges[:-1], edges[1:]):
        sel = local[(local[:, 0] >= a) & (local[:, 0] < b)]
        if len(sel) < 3:
            prof.append((a, b, 0.0))
            continue
        wy = np.ptp(sel[:, 1])
        wz = np.ptp(sel[:, 2])
        prof.append((a, b, 0.5 * (wy + wz)))
    segs: list[list[float]] = []
    for a, b, w in prof:
        if segs and w > 0 and segs[-1][2] > 0 and max(w, segs[-1][2]) / max(min(w, segs[-1][2]), 1e-6) < CHANGE:
            n = (segs[-1][1] - segs[-1][0]) / BIN_M
            segs[-1][1] = b
            segs[-1][2] = (segs[-1][2] * n + w) / (n + 1)
        else:
            segs.append([a, b, w])
    cands = [s for s in segs if s[1] - s[0] >= MIN_HANDLE_M and HANDLE_WIDTH_M[0] <= s[2] <= HANDLE_WIDTH_M[1]]
    if not cands:   # nothing handle-like: the longest segment
        cands = [max(segs, key=lambda s: s[1] - s[0])]
    best = max(cands, key=lambda s: (s[1] - s[0]) * s[2])
    return Handle(float(best[0]), float(best[1]), float(best[2]), tuple(tuple(map(float, s)) for s in segs))


# ----------------------------------------------------------------------------- the tool's own symmetry

#: the turns about the primary axis tried as symmetries (degrees): every n-fold one for n = 2, 3, 4, 6, 8
SYMMETRY_TRIALS_DEG = (180.0, 120.0, 90.0, 60.0, 45.0)
#: a turn is a symmetry when every turned surface sample lies within this of the surface (m)
SYMMETRY_TOL_M = 0.0005


@lru_cache(maxsize=16)
def _symmetries_cached(vertices: bytes, faces: bytes, nv: int, nf: int) -> tuple[float, ...]:
    import trimesh

    from .configure import primary_axis

    mesh = trimesh.Trimesh(np.frombuffer(vertices).reshape(nv, 3), np.frombuffer(faces, dtype=np.int64).reshape(nf, 3),
                           process=False)
    T_tool_box, _ = primary_axis(mesh)
    pts, _ = trimesh.sample.sample_surface(mesh, 1500, seed=1)
    out = [0.0]
    for deg in SYMMETRY_TRIALS_DEG:
        turns = np.deg2rad(deg) * np.arange(1, int(round(360.0 / deg)))
        ok = True
        for a in turns:   # the turned samples' distance to the surface itself
            T = T_tool_box @ se3.transform_from(se3.so3_exp([a, 0.0, 0.0])) @ se3.inv(T_tool_box)
            d = mesh.nearest.on_surface(pts @ T[:3, :3].T + T[:3, 3])[1]
            if np.max(d) > SYMMETRY_TOL_M:
                ok = False
                break
        if ok:
            out += [float(np.degrees(a)) for a in turns]
    return tuple(sorted(set(round(x, 6) for x in out)))


def axis_symmetries(mesh) -> tuple[float, ...]:  # noqa: ANN001 - trimesh.Trimesh
    """The turns (degrees, 0 included) about the tool's primary axis (through its box centre) that map
    its surface onto itself: each turn of :data:`SYMMETRY_TRIALS_DEG` (and its multiples) is tried by
    turning surface samples and measuring their distance to the tool's surface (within
    :data:`SYMMETRY_TOL_M`). A round screwdriver with a flat blade has (0, 180); a spoon only 0."""
    v = np.ascontiguousarray(mesh.vertices, dtype=float)
    f = np.ascontiguousarray(mesh.faces, dtype=np.int64)
    return _symmetries_cached(v.tobytes(), f.tobytes(), len(v), len(f))


def symmetric_turns(mesh) -> np.ndarray:  # noqa: ANN001
    """``T_tool_tool'`` (K, 4, 4): the tool's own symmetries about its primary axis (see
    :func:`axis_symmetries`) as transforms in the tool frame (identity first)."""
    from .configure import primary_axis

    T_tool_box, _ = primary_axis(mesh)
    return np.array([T_tool_box @ se3.transform_from(se3.so3_exp([np.deg2rad(a), 0.0, 0.0])) @ se3.inv(T_tool_box)
                     for a in axis_symmetries(mesh)])
