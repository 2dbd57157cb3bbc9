"""The physical robot of a scenario, read from its URDF: the one description every plant is built from.

`PhysicalRobot.from_urdf(path, base, tip)` reads the URDF (our own reader, xml.etree) and keeps
what a plant simulates, with the conventions of `brace-control` (docs/model.md):

- the moving joints of the chain from `base` to `tip`, in chain order; a joint whose name starts
  with `virtual_` and whose child link has no `<inertial>` is *virtual* (paper Sec. 6.2): it is
  left out of the plant, as is everything below it (which must be massless), because the
  controller shells own the virtual joints;
- moving joints off the chain are locked at zero (merged into their body, as brace does);
- links on fixed (or locked) joints are merged into the body they hang from: one mass, centre of
  mass and inertia per moving body; every link keeps its name as a `Frame` (body, placement);
- per joint: placement in the parent body frame (before the joint motion), unit axis, limits,
  damping and friction (`<dynamics>`) and effort: the actuator facts a scenario's `[actuators]`
  may replace (actuators.py); the plants apply the friction only with `[plant] friction = true`.

A body's frame is the URDF joint frame after the joint motion: `parent * origin * Rot(axis, q)`.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .spatial import Mat, combine_inertia, xyz_rpy

VIRTUAL_PREFIX = "virtual_"
MOVING = ("revolute", "continuous", "prismatic")


class RobotError(ValueError):
    """A URDF the plants cannot use; the message names the file, element and fault."""


@dataclass(frozen=True)
class Inertial:
    """A link's `<inertial>`: mass (kg), centre of mass and inertia about it (kg m^2), link axes."""

    mass: float
    com: Mat
    inertia: Mat


@dataclass(frozen=True)
class UrdfJoint:
    name: str
    kind: str
    parent: str
    child: str
    origin: Mat  # 4x4, parent link -> joint frame
    axis: Mat  # unit, joint frame
    lower: float
    upper: float
    velocity: float
    effort: float
    damping: float
    friction: float


@dataclass(frozen=True)
class Joint:
    """A physical moving joint of the plant."""

    name: str
    kind: str  # "revolute" or "prismatic" (continuous joints are revolute without limits)
    parent: int  # parent body index, -1 for the base
    placement: Mat  # 4x4, parent body frame -> joint frame before the motion
    axis: Mat  # unit, joint frame
    lower: float
    upper: float
    velocity: float
    effort: float
    damping: float
    friction: float


@dataclass(frozen=True)
class Frame:
    """A named link: the body it is fixed to (-1: the base) and its placement there."""

    name: str
    body: int
    placement: Mat


@dataclass
class PhysicalRobot:
    """What every plant simulates (see the module doc)."""

    file: Path
    name: str
    base: str
    tip: str
    joints: list[Joint]
    #: Per body (= per joint): mass (kg), centre of mass and inertia about it in body axes.
    masses: list[float]
    coms: list[Mat]
    inertias: list[Mat]
    frames: dict[str, Frame]
    #: Virtual joints of the chain, in chain order (not simulated).
    virtual_joints: list[str]
    #: Links moved by a virtual joint (no plant frame).
    virtual_links: list[str]
    locked_joints: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    #: The URDF as read (for chains to other frames).
    urdf: Urdf | None = None

    def chain(self, tip: str | None = None) -> list[str]:
        """Names of the moving joints from the base to `tip` (default: the task frame), in chain
        order, virtual ones included: the joint order of `brace inspect --tip TIP`."""
        assert self.urdf is not None
        parent = {j.child: j for j in self.urdf.joints}
        names: list[str] = []
        cursor = tip or self.tip
        while cursor != self.base:
            if cursor not in parent or len(names) > len(self.urdf.joints):
                raise RobotError(f"{self.file}: '{tip}' is not below base '{self.base}'")
            j = parent[cursor]
            if j.kind in MOVING:
                names.append(j.name)
            cursor = j.parent
        return names[::-1]

    @property
    def nv(self) -> int:
        return len(self.joints)

    @property
    def joint_names(self) -> list[str]:
        return [j.name for j in self.joints]

    def frame(self, name: str, role: str) -> Frame:
        if name in self.frames:
            return self.frames[name]
        if name in self.virtual_links:
            raise RobotError(
                f"{self.file}: {role} '{name}' is moved by virtual joints ({', '.join(self.virtual_joints)}); "
                "a plant simulates the physical arm only, so its loads must act on a physical link"
            )
        raise RobotError(f"{self.file}: {role} '{name}' is not a link below '{self.base}' (links: {', '.join(self.frames)})")

    def random_state(self, rng: np.random.Generator) -> tuple[Mat, Mat]:
        """A random `(q, qd)`: positions within the joint limits (continuous joints in [-pi, pi]),
        velocities within the velocity limits (at most 3 rad/s or m/s where a limit is larger)."""
        q = np.empty(self.nv)
        qd = np.empty(self.nv)
        for i, j in enumerate(self.joints):
            lo = j.lower if math.isfinite(j.lower) else -math.pi
            hi = j.upper if math.isfinite(j.upper) else math.pi
            q[i] = rng.uniform(lo, hi)
            v = min(j.velocity, 3.0) if math.isfinite(j.velocity) else 3.0
            qd[i] = rng.uniform(-v, v)
        return q, qd

    @staticmethod
    def from_urdf(path: str | Path, base: str, tip: str) -> PhysicalRobot:
        return build(read_urdf(Path(path)), Path(path), base, tip)


@dataclass
class Urdf:
    name: str
    links: dict[str, Inertial | None]
    joints: list[UrdfJoint]


def _floats(file: Path, where: str, text: str | None, count: int, default: str) -> Mat:
    raw = (text if text is not None else default).split()
    try:
        values = np.array([float(v) for v in raw])
    except ValueError:
        raise RobotError(f"{file}: {where}: expected {count} numbers, got '{text}'") from None
    if values.shape != (count,) or not np.all(np.isfinite(values)):
        raise RobotError(f"{file}: {where}: expected {count} finite numbers, got '{text}'")
    return values


def _attr(file: Path, where: str, element: ET.Element | None, name: str, default: float | None) -> float:
    text = None if element is None else element.get(name)
    if text is None:
        if default is None:
            raise RobotError(f"{file}: {where}: attribute '{name}' is missing")
        return default
    try:
        return float(text)
    except ValueError:
        raise RobotError(f"{file}: {where}: attribute '{name}' = '{text}' is not a number") from None


def read_urdf(file: Path) -> Urdf:
    """Links (with their `<inertial>`) and joints of a URDF file."""
    try:
        root = ET.parse(file).getroot()
    except (OSError, ET.ParseError) as e:
        raise RobotError(f"{file}: cannot read URDF: {e}") from None
    if root.tag != "robot":
        raise RobotError(f"{file}: the root element is <{root.tag}>, expected <robot>")
    links: dict[str, Inertial | None] = {}
    for link in root.findall("link"):
        name = link.get("name")
        if not name:
            raise RobotError(f"{file}: a <link> has no name")
        if name in links:
            raise RobotError(f"{file}: link '{name}' is defined twice")
        inertial = link.find("inertial")
        if inertial is None:
            links[name] = None
            continue
        where = f"link '{name}' <inertial>"
        origin = inertial.find("origin")
        xyz = _floats(file, f"{where} <origin xyz>", None if origin is None else origin.get("xyz"), 3, "0 0 0")
        rpy = _floats(file, f"{where} <origin rpy>", None if origin is None else origin.get("rpy"), 3, "0 0 0")
        mass = _attr(file, f"{where} <mass>", inertial.find("mass"), "value", None)
        i = inertial.find("inertia")
        if i is None:
            raise RobotError(f"{file}: {where}: <inertia> is missing")
        ixx, ixy, ixz, iyy, iyz, izz = (_attr(file, f"{where} <inertia>", i, k, None) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"))
        tensor = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        if not (math.isfinite(mass) and mass >= 0.0) or not np.all(np.isfinite(tensor)):
            raise RobotError(f"{file}: {where}: mass and inertia must be finite, mass >= 0")
        rot = xyz_rpy(xyz, rpy)[:3, :3]
        links[name] = Inertial(mass=mass, com=xyz, inertia=rot @ tensor @ rot.T)
    joints: list[UrdfJoint] = []
    for j in root.findall("joint"):
        name = j.get("name") or ""
        kind = j.get("type") or ""
        where = f"joint '{name}'"
        if not name:
            raise RobotError(f"{file}: a <joint> has no name")
        parent, child = j.find("parent"), j.find("child")
        if parent is None or child is None or not parent.get("link") or not child.get("link"):
            raise RobotError(f"{file}: {where}: needs <parent link> and <child link>")
        origin = j.find("origin")
        xyz = _floats(file, f"{where} <origin xyz>", None if origin is None else origin.get("xyz"), 3, "0 0 0")
        rpy = _floats(file, f"{where} <origin rpy>", None if origin is None else origin.get("rpy"), 3, "0 0 0")
        axis_el = j.find("axis")
        axis = _floats(file, f"{where} <axis xyz>", None if axis_el is None else axis_el.get("xyz"), 3, "1 0 0")
        norm = float(np.linalg.norm(axis))
        if kind in MOVING and norm < 1e-12:
            raise RobotError(f"{file}: {where} <axis xyz>: must be a non-zero vector")
        limit = j.find("limit")
        if kind in ("revolute", "prismatic") and limit is None:
            raise RobotError(f"{file}: {where}: <limit> is missing (URDF requires it for {kind} joints)")
        if kind == "continuous":
            lower, upper = -math.inf, math.inf
        else:
            lower = _attr(file, f"{where} <limit>", limit, "lower", 0.0)
            upper = _attr(file, f"{where} <limit>", limit, "upper", 0.0)
        velocity = _attr(file, f"{where} <limit>", limit, "velocity", math.inf) if limit is not None else math.inf
        effort = _attr(file, f"{where} <limit>", limit, "effort", math.inf) if limit is not None else math.inf
        dyn = j.find("dynamics")
        damping = _attr(file, f"{where} <dynamics>", dyn, "damping", 0.0)
        friction = _attr(file, f"{where} <dynamics>", dyn, "friction", 0.0)
        if not (math.isfinite(damping) and damping >= 0.0):
            raise RobotError(f"{file}: {where} <dynamics damping>: must be a finite number >= 0, got {damping}")
        joints.append(
            UrdfJoint(name, kind, parent.get("link", ""), child.get("link", ""), xyz_rpy(xyz, rpy), axis / max(norm, 1e-300),
                      lower, upper, velocity, effort, damping, friction)
        )
    return Urdf(name=root.get("name", ""), links=links, joints=joints)


def build(urdf: Urdf, file: Path, base: str, tip: str) -> PhysicalRobot:
    for name, role in ((base, "base"), (tip, "tip")):
        if name not in urdf.links:
            raise RobotError(f"{file}: {role} link '{name}' is not in the URDF (links: {', '.join(urdf.links)})")
    parent_joint: dict[str, UrdfJoint] = {}
    children: dict[str, list[UrdfJoint]] = {}
    for j in urdf.joints:
        for link in (j.parent, j.child):
            if link not in urdf.links:
                raise RobotError(f"{file}: joint '{j.name}' names unknown link '{link}'")
        if j.child in parent_joint:
            raise RobotError(f"{file}: link '{j.child}' is the child of both '{parent_joint[j.child].name}' and '{j.name}'")
        if j.kind not in MOVING and j.kind != "fixed":
            raise RobotError(f"{file}: joint '{j.name}': type '{j.kind}' is not supported (revolute, continuous, prismatic, fixed)")
        parent_joint[j.child] = j
        children.setdefault(j.parent, []).append(j)
    # The URDF root must be the base: the plants put the base at the world origin, gravity -z.
    root = base
    seen = 0
    while root in parent_joint:
        root = parent_joint[root].parent
        seen += 1
        if seen > len(urdf.joints):
            raise RobotError(f"{file}: the joints above '{base}' form a loop")
    if root != base:
        raise RobotError(f"{file}: base '{base}' is not the URDF's root link ('{root}'); the plants need the base at the root")
    path: list[str] = []
    cursor = tip
    while cursor != base:
        if cursor not in parent_joint:
            raise RobotError(f"{file}: tip '{tip}' is not below base '{base}'")
        path.append(parent_joint[cursor].name)
        cursor = parent_joint[cursor].parent
        if len(path) > len(urdf.joints):
            raise RobotError(f"{file}: the joints above '{tip}' form a loop")
    on_chain = set(path)

    def is_virtual(j: UrdfJoint) -> bool:
        return j.kind in MOVING and j.name.startswith(VIRTUAL_PREFIX) and urdf.links[j.child] is None

    joints: list[Joint] = []
    parts: list[list[tuple[float, Mat, Mat]]] = []
    frames: dict[str, Frame] = {base: Frame(base, -1, np.eye(4))}
    virtual_joints: list[str] = []
    virtual_links: list[str] = []
    locked: list[str] = []
    # Depth-first from the base: (link, body, body_from_link, moved by a virtual joint).
    stack: list[tuple[str, int, Mat, str | None]] = [(base, -1, np.eye(4), None)]
    visited = 0
    while stack:
        link, body, body_from_link, virtual_above = stack.pop()
        visited += 1
        if visited > len(urdf.links):
            raise RobotError(f"{file}: the links below '{base}' form a loop")
        inertial = urdf.links[link]
        if virtual_above is not None:
            if link != base:
                virtual_links.append(link)
            if inertial is not None and inertial.mass > 0.0:
                raise RobotError(f"{file}: link '{link}' has mass {inertial.mass} kg but is moved by virtual joint '{virtual_above}' (virtual joints carry no mass)")
        elif link != base:
            frames[link] = Frame(link, body, body_from_link)
            if body >= 0 and inertial is not None:
                rot, p = body_from_link[:3, :3], body_from_link[:3, 3]
                parts[body].append((inertial.mass, rot @ inertial.com + p, rot @ inertial.inertia @ rot.T))
        for j in children.get(link, []):
            placed = body_from_link @ j.origin
            if virtual_above is not None:
                if j.kind in MOVING and not is_virtual(j):
                    raise RobotError(f"{file}: physical joint '{j.name}' is below virtual joint '{virtual_above}'; a plant cannot simulate it")
                if is_virtual(j) and j.name in on_chain:
                    virtual_joints.append(j.name)
                stack.append((j.child, body, placed, virtual_above))
            elif j.kind in MOVING and j.name in on_chain:
                if is_virtual(j):
                    virtual_joints.append(j.name)
                    stack.append((j.child, body, placed, j.name))
                    continue
                if urdf.links[j.child] is None:
                    raise RobotError(f"{file}: joint '{j.name}' moves link '{j.child}', which has no <inertial>")
                kind = "prismatic" if j.kind == "prismatic" else "revolute"
                joints.append(Joint(j.name, kind, body, placed, j.axis, j.lower, j.upper, j.velocity, j.effort, j.damping, j.friction))
                parts.append([])
                stack.append((j.child, len(joints) - 1, np.eye(4), None))
            else:
                if j.kind in MOVING:
                    locked.append(j.name)
                stack.append((j.child, body, placed, None))
    masses, coms, inertias = [], [], []
    for b, body_parts in enumerate(parts):
        m, c, i = combine_inertia(body_parts)
        if m <= 0.0:
            raise RobotError(f"{file}: the body moved by joint '{joints[b].name}' has no mass")
        masses.append(m)
        coms.append(c)
        inertias.append(i)
    warnings = [f"joint '{n}' is not on the chain {base} -> {tip}: locked at zero" for n in locked]
    return PhysicalRobot(file, urdf.name, base, tip, joints, masses, coms, inertias, frames, virtual_joints, virtual_links, locked, warnings, urdf)
