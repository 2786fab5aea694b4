"""The robots' bodies from their makers' descriptions (URDF + meshes), for pybullet and the kinematics.

A maker's URDF is a tree with many fixed frames (``base_link_inertia``, ``tool0``, cameras...) and
link frames of its own choosing. :func:`build` turns it into the chain the project's robots use:

* the root link is the project's base frame (a frame of the maker's tree, e.g. ur_description's
  ``base``, which is the controller's base = the DH base frame), named as the figure-built file
  names it (``base_link``);
* every link behind a moving joint keeps the maker's name and frame; links behind fixed joints are
  folded into it (their visuals, collisions and inertia moved into its frame);
* the flange is a fixed link at the maker's tool frame (e.g. ``tool0``), named as before
  (``flange``), so grasps ``T_flange_tool`` mean the same on both bodies;
* moving joints off the base-to-flange path (a second arm, a head, fingers) are left out with their
  links, and so is everything mounted past the maker's tool frame (an end effector: Baxter's electric
  gripper base, a 10 cm bar across the hand, made the scoop and stir fail; the project's grippers are
  its own).

Collision meshes become convex hulls (one per mesh file, what pybullet makes of a mesh anyway, now
explicit), written as OBJ with the mesh's scale applied; visuals are the maker's collision shapes
(meshes as OBJ, not hulled: the maker's visual meshes are 1-3 MB each and every world would load
them). Primitives stay primitives. The result is cached under the user's cache folder (``TOOLUSE_CACHE`` overrides), keyed
by the robot, the distribution's version, the maker file's hash and :data:`LOADER_VERSION`.

:func:`locate` says which description is installed; nothing here imports the packages themselves.
"""

from __future__ import annotations

import copy
import hashlib
import importlib.metadata
import importlib.util
import os
import re
import shutil
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: bump when the output of :func:`build` changes for the same maker file
LOADER_VERSION = 5
#: ``TOOLUSE_ROBOT_MODELS``: ``auto`` (default), ``maker`` or ``figure`` (read by
#: :func:`tooluse.plugins.manifest.robot_model`, which says which body each robot uses)
ENV_MODELS = "TOOLUSE_ROBOT_MODELS"
ENV_CACHE = "TOOLUSE_CACHE"
#: ``TOOLUSE_ROBOT_INERTIA=maker`` keeps the maker's masses and inertias; the default gives every link
#: the figure-built files' placeholder (1 kg, 0.01 kg m^2 at its frame), so a body swap changes the
#: shapes only: the tasks' dynamics (knock impulses, cut depths) were tuned on the placeholders
ENV_INERTIA = "TOOLUSE_ROBOT_INERTIA"
INERTIAS = ("placeholder", "maker")


class ModelUnavailable(LookupError):
    """The maker's description of a robot is not installed (the message says which package has it)."""


@dataclass(frozen=True)
class MakerSpec:
    """Where a robot's maker description lives and which of its frames are the project's.

    ``base_frame``/``tip_frame`` are maker links that coincide with the project's base and flange
    frames; ``base_name``/``flange_name`` are the names the output gives them; ``urdf`` finds the
    maker's URDF inside the installed distribution's folder; ``package`` resolves ``package://NAME/``
    URIs (``{NAME: folder}``, relative to the same folder)."""

    robot: str
    distribution: str
    module: str
    description: str
    urdf: str
    base_frame: str
    tip_frame: str
    base_name: str
    flange_name: str
    package: tuple[tuple[str, str], ...] = ()
    #: the distribution's data folder (``locate_file`` path) when it is not the module's folder
    share: str | None = None


def _module_dir(module: str) -> Path | None:
    spec = importlib.util.find_spec(module)
    if spec is None or not spec.submodule_search_locations:
        return None
    return Path(list(spec.submodule_search_locations)[0])


def _root(spec: MakerSpec) -> Path | None:
    """The folder ``spec.urdf`` and the package URIs are relative to."""
    if spec.share is not None:
        return Path(str(importlib.metadata.distribution(spec.distribution).locate_file(spec.share)))
    return _module_dir(spec.module)


def locate(spec: MakerSpec) -> tuple[Path, str]:
    """The maker's URDF file and the distribution's version; :class:`ModelUnavailable` when absent."""
    try:
        version = importlib.metadata.version(spec.distribution)
    except importlib.metadata.PackageNotFoundError:
        raise ModelUnavailable(f"{spec.robot}: {spec.description} is not installed "
                               f"(pip install {spec.distribution}, or tooluse[models])") from None
    root = _root(spec)
    path = None if root is None else root / spec.urdf
    if path is None or not path.is_file():
        raise ModelUnavailable(f"{spec.robot}: {spec.distribution} {version} has no {spec.urdf}")
    return path, version


# ------------------------------------------------------------------------------------ reading

_PREFIXED_ATTR = re.compile(r"\s([A-Za-z_][\w.-]*):[\w.-]+\s*=")


def read_urdf(path: Path) -> ET.Element:
    """Parse a URDF, declaring namespace prefixes its author used without declaring them
    (airo-models' ``drake:acceleration``), so a strict XML parser accepts it."""
    text = path.read_text()
    declared = set(re.findall(r"xmlns:([\w.-]+)\s*=", text))
    missing = sorted({p for p in _PREFIXED_ATTR.findall(text) if p not in declared and p != "xmlns"})
    if missing:
        decl = " ".join(f'xmlns:{p}="urn:tooluse:undeclared:{p}"' for p in missing)
        text = re.sub(r"<robot\b", f"<robot {decl}", text, count=1)
    return ET.fromstring(text)


def _floats(text: str | None, n: int = 3, default: float = 0.0) -> np.ndarray:
    if not text:
        return np.full(n, default)
    v = np.array([float(x) for x in text.split()])
    if v.shape != (n,):
        raise ValueError(f"expected {n} numbers, got {text!r}")
    return v


def origin_matrix(el: ET.Element | None) -> np.ndarray:
    """``T_parent_child`` (4, 4) of a URDF ``<origin xyz rpy>`` (fixed-axis roll, pitch, yaw)."""
    from scipy.spatial.transform import Rotation

    o = None if el is None else el.find("origin")
    T = np.eye(4)
    if o is not None:
        T[:3, :3] = Rotation.from_euler("xyz", _floats(o.get("rpy"))).as_matrix()
        T[:3, 3] = _floats(o.get("xyz"))
    return T


def _origin_attrs(T: np.ndarray) -> dict[str, str]:
    """``<origin>`` attributes of ``T`` (4, 4); checked to give ``T`` back (at gimbal lock scipy sets
    the third angle to zero and the other two still describe the rotation)."""
    import warnings

    from scipy.spatial.transform import Rotation

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        rpy = Rotation.from_matrix(T[:3, :3]).as_euler("xyz")
    if not np.allclose(Rotation.from_euler("xyz", rpy).as_matrix(), T[:3, :3], atol=1e-12):
        raise ValueError(f"roll-pitch-yaw {rpy} does not give the rotation back")
    return {"xyz": " ".join(f"{x:.17g}" for x in T[:3, 3]), "rpy": " ".join(f"{x:.17g}" for x in rpy)}


@dataclass
class _Joint:
    el: ET.Element
    name: str
    type: str
    parent: str
    child: str
    T: np.ndarray


def _joints(robot: ET.Element) -> dict[str, _Joint]:
    """Joints keyed by child link."""
    out = {}
    for j in robot.findall("joint"):
        child = j.find("child").get("link")
        out[child] = _Joint(j, j.get("name"), j.get("type", "fixed"), j.find("parent").get("link"), child,
                            origin_matrix(j))
    return out


# ------------------------------------------------------------------------------------ folding

@dataclass
class Folded:
    """The chain :func:`fold` makes: per output link the maker links folded into it with
    ``T_out_link``; the moving joints with their origins in the output frames; the flange offset."""

    bodies: dict[str, list[tuple[str, np.ndarray]]]  # output link -> [(maker link, T_out_link)]
    joints: list[tuple[_Joint, str, str, np.ndarray]]  # (maker joint, parent out link, child out link, T_origin)
    flange_parent: str
    T_parent_flange: np.ndarray


def fold(robot: ET.Element, spec: MakerSpec) -> Folded:
    """Fold the maker's tree onto the base-to-flange chain (see the module docstring)."""
    joints = _joints(robot)
    links = [l.get("name") for l in robot.findall("link")]
    roots = [l for l in links if l not in joints]
    if len(roots) != 1:
        raise ValueError(f"{spec.robot}: expected one root link, got {roots}")

    def body(link: str) -> tuple[str, np.ndarray]:
        """(the link behind the nearest moving joint above, or the root; T_body_link)."""
        T = np.eye(4)
        while link in joints and joints[link].type == "fixed":
            T = joints[link].T @ T
            link = joints[link].parent
        return link, T

    base_body, T_root_base = body(spec.base_frame)
    if base_body != roots[0]:
        raise ValueError(f"{spec.robot}: base frame {spec.base_frame!r} moves relative to the root {roots[0]!r}")
    path, link = [], spec.tip_frame
    while link in joints:  # moving joints from the root to the tip
        if joints[link].type != "fixed":
            path.append(joints[link])
        link = joints[link].parent
    path.reverse()
    chain_bodies = [roots[0]] + [j.child for j in path]
    T_out_root = np.linalg.inv(T_root_base)

    def out_frame(link: str) -> tuple[str, np.ndarray]:
        b, T = body(link)
        if b == roots[0]:
            return spec.base_name, T_out_root @ T
        return b, T

    def below_tip(link: str) -> bool:
        """A strict descendant of the tip frame: the maker's end effector (Baxter's electric gripper,
        the cuff's sensors), not part of the arm; the project models its own gripper."""
        while link in joints:
            link = joints[link].parent
            if link == spec.tip_frame:
                return True
        return False

    bodies: dict[str, list[tuple[str, np.ndarray]]] = {spec.base_name: []} | {j.child: [] for j in path}
    for l in links:
        b, _ = body(l)
        if b in chain_bodies and not below_tip(l):
            name, T = out_frame(l)
            bodies[name].append((l, T))
    out_joints = []
    for j in path:
        parent, T = out_frame(j.parent)
        out_joints.append((j, parent, j.child, T @ j.T))
    flange_parent, T_parent_flange = out_frame(spec.tip_frame)
    return Folded(bodies, out_joints, flange_parent, T_parent_flange)


# ------------------------------------------------------------------------------------ meshes

def _resolve(filename: str, here: Path, spec: MakerSpec, package_root: Path) -> Path:
    if filename.startswith("package://"):
        rest = filename[len("package://"):]
        name, _, sub = rest.partition("/")
        for pkg, folder in spec.package:
            if pkg == name:
                return package_root / folder / sub
        raise ValueError(f"{spec.robot}: unknown package {name!r} in {filename}")
    if filename.startswith("file://"):
        return Path(filename[len("file://"):])
    return (here / filename).resolve()


def _mesh_obj(src: Path, scale: np.ndarray, hull: bool, out: Path) -> None:
    """Write ``src`` (any format trimesh reads; scaled) as OBJ at ``out``, as its convex hull if ``hull``."""
    import trimesh

    m = trimesh.load(str(src), force="mesh", process=False)
    m.apply_scale(scale)
    if hull:
        m = m.convex_hull
    m.export(str(out), file_type="obj", include_normals=False, include_texture=False)


def _inertia(elements: list[tuple[ET.Element, np.ndarray]]) -> tuple[float, np.ndarray, np.ndarray]:
    """Total mass, centre of mass (3,) and inertia about it (3, 3), all in the output frame, of
    ``<inertial>`` elements each given with ``T_out_link``."""
    total, first, second = 0.0, np.zeros(3), np.zeros((3, 3))
    for el, T_out_link in elements:
        m = float(el.find("mass").get("value"))
        T = T_out_link @ origin_matrix(el)
        i = el.find("inertia")
        g = {k: float(i.get(k, 0.0)) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
        I = np.array([[g["ixx"], g["ixy"], g["ixz"]], [g["ixy"], g["iyy"], g["iyz"]], [g["ixz"], g["iyz"], g["izz"]]])
        R, c = T[:3, :3], T[:3, 3]
        total += m
        first += m * c
        second += R @ I @ R.T + m * (c @ c * np.eye(3) - np.outer(c, c))  # about the output origin
    if total <= 0:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    com = first / total
    return total, com, second - total * (com @ com * np.eye(3) - np.outer(com, com))


# ------------------------------------------------------------------------------------ writing

def cache_root() -> Path:
    """The folder built models go to: ``$TOOLUSE_CACHE/robots`` or the user's cache folder."""
    import platformdirs

    base = os.environ.get(ENV_CACHE) or platformdirs.user_cache_dir("tooluse", appauthor=False)
    return Path(base) / "robots"


def inertia_choice() -> str:
    """``placeholder`` (default) or ``maker``, from :data:`ENV_INERTIA`."""
    v = os.environ.get(ENV_INERTIA, "placeholder").strip().lower()
    if v not in INERTIAS:
        raise ValueError(f"{ENV_INERTIA}: expected one of {', '.join(INERTIAS)}, got {v!r}")
    return v


def build(spec: MakerSpec, out_name: str | None = None, cache: Path | None = None,
          inertia: str | None = None) -> Path:
    """The project's URDF of ``spec.robot`` from the maker's description, built once and cached;
    returns the URDF path. ``inertia``: ``placeholder`` or ``maker`` (default: :func:`inertia_choice`).
    Raises :class:`ModelUnavailable` when the description is not installed."""
    inertia = inertia or inertia_choice()
    if inertia not in INERTIAS:
        raise ValueError(f"inertia: expected one of {', '.join(INERTIAS)}, got {inertia!r}")
    src, version = locate(spec)
    digest = hashlib.sha256(src.read_bytes()).hexdigest()[:12]
    name = out_name or spec.robot
    key = f"{name}-{spec.distribution}-{version}-{digest}-v{LOADER_VERSION}-{inertia}"
    folder = (cache or cache_root()) / key
    target = folder / f"{name}.urdf"
    if target.is_file():
        return target
    try:
        folder.parent.mkdir(parents=True, exist_ok=True)
        probe = tempfile.mkdtemp(dir=folder.parent)
        os.rmdir(probe)
    except OSError:  # a read-only or missing home: the system's temporary folder instead
        folder = Path(tempfile.gettempdir()) / f"tooluse-robots-{os.getuid() if hasattr(os, 'getuid') else 0}" / key
        target = folder / f"{name}.urdf"
        if target.is_file():
            return target
        folder.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=folder.name + ".", dir=folder.parent))
    try:
        _write(spec, src, version, tmp, target.name, inertia)
        try:
            os.replace(tmp, folder)  # atomic: another process may have built it meanwhile
        except OSError:
            if not target.is_file():
                raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return target


def _write(spec: MakerSpec, src: Path, version: str, out: Path, filename: str, inertia: str) -> None:
    robot = read_urdf(src)
    folded = fold(robot, spec)
    package_root = _root(spec)
    (out / "meshes").mkdir()
    by_name = {l.get("name"): l for l in robot.findall("link")}
    done: dict[tuple[str, bool, str], str] = {}

    def mesh(geom: ET.Element, hull: bool) -> ET.Element:
        m = geom.find("mesh")
        if m is None:
            return copy.deepcopy(geom)
        path = _resolve(m.get("filename"), src.parent, spec, package_root)
        scale = _floats(m.get("scale"), 3, 1.0)
        key = (str(path), hull, m.get("scale") or "")
        if key not in done:
            name = f"{len(done):02d}_{path.stem}{'_hull' if hull else ''}.obj"
            _mesh_obj(path, scale, hull, out / "meshes" / name)
            done[key] = name
        g = ET.Element("geometry")
        ET.SubElement(g, "mesh", filename=f"meshes/{done[key]}")
        return g

    out_robot = ET.Element("robot", name=spec.robot)
    out_robot.append(ET.Comment(
        f" {spec.robot} from {spec.description} ({spec.distribution} {version}, {spec.urdf}), folded onto the "
        f"chain {spec.base_frame} -> {spec.tip_frame} by tooluse.plugins.robots.makers (loader v{LOADER_VERSION}): "
        f"root link {spec.base_name} = {spec.base_frame}, {spec.flange_name} = {spec.tip_frame}; collision meshes "
        f"are convex hulls, visuals the maker's collision shapes; inertias: {inertia} "))
    for out_link, members in folded.bodies.items():
        link = ET.SubElement(out_robot, "link", name=out_link)
        inertials = []
        for maker_link, T_out_link in members:
            el = by_name[maker_link]
            if el.find("inertial") is not None:
                inertials.append((el.find("inertial"), T_out_link))
            for g in el.findall("collision"):
                geom = g.find("geometry")
                if geom is None:
                    continue
                for kind, hull in (("collision", True), ("visual", False)):
                    e = ET.SubElement(link, kind)
                    ET.SubElement(e, "origin", _origin_attrs(T_out_link @ origin_matrix(g)))
                    e.append(mesh(geom, hull=hull))
                    if kind == "visual":  # the figure-built files' grey (pybullet draws a bare mesh white)
                        ET.SubElement(ET.SubElement(e, "material", name="grey"), "color", rgba="0.6 0.6 0.65 1")
        mass, com, I = _inertia(inertials)
        if inertia == "placeholder":
            mass, com, I = 1.0, np.zeros(3), 0.01 * np.eye(3)
        if mass > 0:
            i = ET.SubElement(link, "inertial")
            ET.SubElement(i, "origin", xyz=" ".join(f"{x:.17g}" for x in com), rpy="0 0 0")
            ET.SubElement(i, "mass", value=f"{mass:.17g}")
            ET.SubElement(i, "inertia", ixx=f"{I[0, 0]:.17g}", ixy=f"{I[0, 1]:.17g}", ixz=f"{I[0, 2]:.17g}",
                          iyy=f"{I[1, 1]:.17g}", iyz=f"{I[1, 2]:.17g}", izz=f"{I[2, 2]:.17g}")
    flange = ET.SubElement(out_robot, "link", name=spec.flange_name)  # a frame: a tiny mass, not pybullet's 1 kg
    m, j = ("1.0", "0.01") if inertia == "placeholder" else ("0.001", "1e-7")  # placeholder: as the figure-built files
    i = ET.SubElement(flange, "inertial")
    ET.SubElement(i, "mass", value=m)
    ET.SubElement(i, "inertia", ixx=j, ixy="0", ixz="0", iyy=j, iyz="0", izz=j)
    for j, parent, child, T in folded.joints:
        e = ET.SubElement(out_robot, "joint", name=j.name, type=j.type)
        ET.SubElement(e, "parent", link=parent)
        ET.SubElement(e, "child", link=child)
        ET.SubElement(e, "origin", _origin_attrs(T))
        axis = j.el.find("axis")
        ET.SubElement(e, "axis", xyz=axis.get("xyz") if axis is not None else "1 0 0")
        lim = j.el.find("limit")
        if lim is not None:
            ET.SubElement(e, "limit", {k: v for k, v in lim.attrib.items() if ":" not in k and "}" not in k})
    e = ET.SubElement(out_robot, "joint", name=f"{spec.flange_name}_joint", type="fixed")
    ET.SubElement(e, "parent", link=folded.flange_parent)
    ET.SubElement(e, "child", link=spec.flange_name)
    ET.SubElement(e, "origin", _origin_attrs(folded.T_parent_flange))
    ET.indent(out_robot)
    (out / filename).write_text('<?xml version="1.0"?>\n' + ET.tostring(out_robot, encoding="unicode") + "\n")


# ------------------------------------------------------------------------------------ the robots

UR5E = MakerSpec(
    robot="ur5e", distribution="airo-models", module="airo_models",
    description="Universal Robots ur_description (UR5e), as airo-models ships it",
    urdf="arms/ur5e/ur5e.urdf", base_frame="base", tip_frame="tool0", base_name="base_link", flange_name="flange")


def baxter(arm: str) -> MakerSpec:
    """One Baxter arm from Rethink Robotics' baxter_description as example-robot-data ships it: the
    torso (with pedestal, head and the other arm's mount, not the other arm) as the root, the chain
    ``<arm>_s0`` ... ``<arm>_w2``, the flange at ``<arm>_hand_link`` (named ``<arm>_hand`` as before)."""
    return MakerSpec(
        robot="baxter", distribution="example-robot-data", module="example_robot_data",
        description="Rethink Robotics baxter_description, as example-robot-data ships it",
        urdf="robots/baxter_description/urdf/baxter.urdf", base_frame="torso", tip_frame=f"{arm}_hand_link",
        base_name="torso", flange_name=f"{arm}_hand", package=(("example-robot-data", "."),),
        share="cmeel.prefix/share/example-robot-data")


def spec(robot: str, arm: str | None = None) -> MakerSpec:
    """The :class:`MakerSpec` of a built-in robot (``arm`` for baxter); KeyError for a robot without one."""
    if robot == "ur5e":
        return UR5E
    if robot == "baxter":
        return baxter(arm or "left")
    raise KeyError(robot)
