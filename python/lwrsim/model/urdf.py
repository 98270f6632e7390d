"""URDF in and out (docs/urdf.md).

:func:`load_urdf` reads the serial chain between a base link and a tip link of a
URDF into a :class:`lwrsim.Robot`: each moving joint becomes one MDH row
(Khalil–Kleinfinger), links attached by fixed joints are merged into the moving
link that carries them with their inertias combined exactly, and every inertia
is re-expressed about the origin of its MDH frame. Nothing is approximated: for a
serial chain an MDH row per joint, plus the base and tool transforms, places
every joint axis exactly, so no extra parameters are needed.

:func:`write_urdf` writes any robot as a URDF (one link per MDH frame, the
joint placements as ``xyz``/``rpy``). What URDF has no element for — drive
inertia, motor-side friction, offsets, acceleration limits, gravity — goes into
``<lwrsim:...>`` elements that other readers ignore and :func:`load_urdf` reads
back, so the file round-trips exactly.

The file is read with the standard library's expat, once, and refused when it
holds a DOCTYPE, an entity declaration or an external reference (nothing is
expanded or fetched); it is written with ElementTree.
"""

from __future__ import annotations

import math
import os
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from xml.parsers import expat

import numpy as np

from .. import _core
from .._core import mdh_transform
from .robot import (
    BOUNDS,
    PARAM_NAMES,
    PARAMS_PER_JOINT,
    Robot,
    RobotFileError,
    RobotInfo,
    _check_bounds,
    _Ctx,
    _Model,
    inertia_check,
)

NS = "https://lwrsim.invalid/urdf"
"""XML namespace of the lwrsim extension elements (the ``lwrsim:`` prefix)."""

_MOVING = ("revolute", "continuous", "prismatic")
_SUPPORTED = _MOVING + ("fixed",)
_P = {name: k for k, name in enumerate(PARAM_NAMES)}
# Below this |sin| two joint axes count as parallel: their common normal is then
# chosen, not computed. MDH rows cannot place nearly parallel axes accurately in
# floating point: taken as parallel, the model is off by about the angle; taken
# as skew, the common normal lies about distance/angle away and the inertias
# about those far origins lose about 2e-16/angle² (relative, measured on arms of
# links near 0.4 m). 7e-6 rad balances the two (a few 1e-6 at worst); a warning
# names such joints. Exactly parallel and clearly skew axes (the usual case) are
# placed to rounding.
_PARALLEL = 7e-6
_NEARLY_PARALLEL = 2e-3


class UrdfError(RobotFileError):
    """A URDF that cannot be read as a serial robot, and why (naming the element)."""


class UrdfWarning(UserWarning):
    """Something in a URDF that was read with an assumption (a missing mesh, a
    joint locked, a limit read as unknown)."""


# --- small geometry -------------------------------------------------------------------


def _inv(t: np.ndarray) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = t[:3, :3].T
    out[:3, 3] = -t[:3, :3].T @ t[:3, 3]
    return out


def _frame(z: np.ndarray, x: np.ndarray, origin: np.ndarray) -> np.ndarray:
    t = np.eye(4)
    t[:3, 0], t[:3, 1], t[:3, 2] = x, np.cross(z, x), z
    t[:3, 3] = origin
    return t


def _perpendicular(z: np.ndarray, hint: np.ndarray) -> np.ndarray:
    """A unit vector perpendicular to z, as close to `hint` as possible."""
    for h in (hint, np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])):
        v = h - (h @ z) * z
        n = np.linalg.norm(v)
        if n > 1e-6:
            return v / n
    raise AssertionError("unreachable: two of the hints are independent")


def mdh_frames(points: list[np.ndarray], axes: list[np.ndarray], hints: list[np.ndarray]):
    """MDH frames 1..n (world poses at q = 0) for joint axes given as a point and a
    unit direction each: z_j along axis j, x_j along the common normal of axes j
    and j+1, O_j its foot on axis j. Where two axes are parallel the common normal
    is taken through the foot of the previous one (r_j = 0). The sense of each x_j
    follows `hints[j]` (the URDF joint frame's x) where that decides it, so a file
    already in MDH form reads back to its own table; the last frame's x is
    `hints[-1]` made perpendicular to z_n. Also returns (j, angle) for each pair of
    axes j, j+1 that is nearly but not exactly parallel (or anti-parallel)."""
    n = len(axes)
    frames, near = [], []
    # The point of axis j where the previous common normal lands (r_j = 0 there).
    foot = points[0]
    for j in range(n):
        u = axes[j]
        if j == n - 1:
            frames.append(_frame(u, _perpendicular(u, hints[j]), foot))
            break
        v, p, q = axes[j + 1], foot, points[j + 1]
        c = np.cross(u, v)
        s = float(np.linalg.norm(c))
        w = q - p
        if 1e-12 < s < _NEARLY_PARALLEL:
            near.append((j, math.asin(min(s, 1.0)) if u @ v > 0 else math.pi - math.asin(min(s, 1.0))))
        if s > _PARALLEL:
            x = c / s
            # Closest points of the two lines: p + a u and q + b v.
            cuv = u @ v  # 1 - cuv² is s², computed from the cross product without cancellation
            a = (w @ u - cuv * (w @ v)) / (s * s)
            b = (cuv * (w @ u) - (w @ v)) / (s * s)
            origin, foot = p + a * u, q + b * v
        else:
            origin = p
            perp = w - (w @ u) * u
            dist = np.linalg.norm(perp)
            # Coincident axes: any normal works.
            x = perp / dist if dist > 1e-12 else _perpendicular(u, hints[j])
            foot = p + perp  # on axis j+1, at the foot of x_j
        if x @ hints[j] < -1e-9 or (abs(x @ hints[j]) <= 1e-9 and x @ (foot - origin) < 0):
            x = -x
        frames.append(_frame(u, x, origin))
    return frames, near


def mdh_row(t: np.ndarray) -> tuple[float, float, float, float]:
    """(alpha, d, theta, r) of a transform that has the MDH form (x_{j-1} ⟂ z_j)."""
    r_ = t[:3, :3]
    alpha = math.atan2(-r_[1, 2], r_[2, 2])
    theta = math.atan2(-r_[0, 1], r_[0, 0])
    p = t[:3, 3]
    r = -p[1] * math.sin(alpha) + p[2] * math.cos(alpha)
    return alpha, float(p[0]), theta, r


# --- reading ----------------------------------------------------------------------------


def _origin(obj) -> np.ndarray:
    o = getattr(obj, "origin", None)
    return np.eye(4) if o is None else np.asarray(o, dtype=float)


def _placement(src: str, what: str, obj) -> np.ndarray:
    """An <origin> as a transform, refused when it is not finite or is farther than
    the robot file's bound on a length (lwrsim.model.robot.BOUNDS) from its parent."""
    t = _origin(obj)
    if not np.all(np.isfinite(t)):
        raise UrdfError(f"{src}: {what}: <origin> holds a value that is not a finite number")
    if np.abs(t[:3, 3]).max() > BOUNDS["length"]:
        raise UrdfError(
            f"{src}: {what}: <origin xyz> {np.abs(t[:3, 3]).max():g} m is beyond {BOUNDS['length']:g} m "
            "(a length of an arm)"
        )
    return t


def _resolve_mesh(filename: str, urdf_dir: Path) -> Path | None:
    """The file a mesh reference names, or None when it cannot be found.
    package://PKG/rest is looked for under ROS_PACKAGE_PATH and the folders above
    the URDF (a folder named PKG, or one holding PKG)."""
    if filename.startswith("package://"):
        pkg, _, rest = filename[len("package://") :].partition("/")
        roots = [Path(p) for p in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if p]
        roots += [urdf_dir, *urdf_dir.parents]
        for root in roots:
            for cand in (root / pkg / rest, root / rest if root.name == pkg else None):
                if cand is not None and cand.is_file():
                    return cand
        return None
    filename = filename.removeprefix("file://")
    p = Path(filename)
    p = p if p.is_absolute() else urdf_dir / p
    return p if p.is_file() else None


def _extensions(root) -> tuple[dict, dict]:
    """The lwrsim extension elements: per-joint attributes and robot-level ones."""
    joints = {}
    for j in root.findall("joint"):
        ext = j.find(f"{{{NS}}}joint")
        if ext is not None:
            joints[j.get("name")] = dict(ext.attrib)
    robot = {}
    g = root.find(f"{{{NS}}}gravity")
    if g is not None:
        robot["gravity"] = g.get("xyz", "")
    desc = root.find(f"{{{NS}}}description")
    if desc is not None:
        robot["description"] = desc.text or ""
    return joints, robot


def _some(names, k: int = 12) -> str:
    names = list(names)
    return ", ".join(names[:k]) + (f", ... ({len(names)} in all)" if len(names) > k else "")


def _float(where: str, field: str, text: str) -> float:
    try:
        x = float(text)
    except (TypeError, ValueError):
        raise UrdfError(f"{where}: {field} = {text!r} is not a number") from None
    return x


# --- parsing ----------------------------------------------------------------------------
#
# The file is read once, by expat (the standard library), into an ElementTree. A URDF
# needs no document type: a DOCTYPE, an entity declaration (the "billion laughs" of
# nested entities) and an external reference (a file or URL to fetch) are refused
# before anything is expanded or fetched. The elements are then read into the small
# records below, with every number checked where it is read.

_MAX_BYTES = 64 * 2**20  # far above any robot description (the largest public ones are a few MB)


@dataclass
class _Origin:
    origin: np.ndarray | None = None


@dataclass
class _Mesh:
    filename: str
    scale: float | np.ndarray | None


@dataclass
class _Geometry:
    mesh: _Mesh | None = None
    box: np.ndarray | None = None  # size
    cylinder: tuple[float, float] | None = None  # radius, length
    sphere: float | None = None  # radius


@dataclass
class _Visual(_Origin):
    geometry: _Geometry | None = None
    rgba: np.ndarray | None = None


@dataclass
class _Inertial(_Origin):
    mass: float = 0.0
    inertia: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))


@dataclass
class _Link:
    name: str
    inertial: _Inertial | None = None
    visuals: list[_Visual] = field(default_factory=list)


@dataclass
class _Limit:
    lower: float | None = None
    upper: float | None = None
    velocity: float | None = None
    effort: float | None = None


@dataclass
class _Joint(_Origin):
    name: str = ""
    type: str = ""
    parent: str = ""
    child: str = ""
    axis: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0]))  # URDF's default
    limit: _Limit | None = None
    damping: float | None = None
    friction: float | None = None
    mimic: str | None = None  # the joint it mimics


def _read_xml(path: Path) -> ET.Element:
    """The document's root element, read by expat with no DOCTYPE, no entity
    declaration and no external reference allowed."""
    src = str(path)

    def refuse(what: str):
        def handler(*_args):
            raise UrdfError(
                f"{src}: {what} is refused: a URDF needs none (entities and external references "
                "are never expanded or fetched)"
            )

        return handler

    def doctype(name, sysid, pubid, has_internal_subset):
        if sysid or pubid:
            raise UrdfError(
                f"{src}: a DOCTYPE that refers to an external document "
                f"({sysid or pubid!r}) is refused: a URDF needs none (external references are never "
                "fetched)"
            )
        state["doctype"] = name

    def end_doctype():
        raise UrdfError(
            f"{src}: a DOCTYPE (<!DOCTYPE {state['doctype']} ...>) is refused: a URDF needs none "
            "(entities and external references are never expanded or fetched)"
        )

    def entity(name, is_parameter_entity, value, base, system_id, public_id, notation_name):
        decl = f"<!ENTITY {'% ' if is_parameter_entity else ''}{name}"
        if value is None:  # a reference to a file or URL
            decl = (
                f"an external entity declaration ({decl} {'SYSTEM' if system_id else 'PUBLIC'} "
                f"{system_id or public_id!r}>)"
            )
        else:
            decl = f"an entity declaration ({decl} ...>)"
        raise UrdfError(
            f"{src}: {decl} is refused: a URDF needs none (entities and external references are "
            "never expanded or fetched)"
        )

    state: dict[str, str] = {}
    builder = ET.TreeBuilder()
    parser = expat.ParserCreate(namespace_separator="}")
    parser.SetParamEntityParsing(expat.XML_PARAM_ENTITY_PARSING_NEVER)
    parser.StartDoctypeDeclHandler = doctype
    parser.EndDoctypeDeclHandler = end_doctype
    parser.EntityDeclHandler = entity
    parser.UnparsedEntityDeclHandler = refuse("an unparsed entity declaration")
    parser.NotationDeclHandler = refuse("a notation declaration")
    parser.ExternalEntityRefHandler = refuse("an external entity reference")
    parser.ordered_attributes = False

    def qname(name: str) -> str:  # expat's "ns}tag" as ElementTree's "{ns}tag"
        return "{" + name if "}" in name else name

    parser.StartElementHandler = lambda tag, attrs: builder.start(qname(tag), {qname(k): v for k, v in attrs.items()})
    parser.EndElementHandler = lambda tag: builder.end(qname(tag))
    parser.CharacterDataHandler = builder.data
    try:
        size = path.stat().st_size
        if size > _MAX_BYTES:
            raise UrdfError(f"{src}: {size / 2**20:.0f} MB is beyond {_MAX_BYTES // 2**20} MB for a URDF")
        parser.Parse(path.read_bytes(), True)
        root = builder.close()
    except expat.ExpatError as e:
        raise UrdfError(
            f"{src}: not a readable URDF: {expat.ErrorString(e.code)}: line {e.lineno}, column {e.offset}"
        ) from None
    except OSError as e:
        raise UrdfError(f"{src}: not a readable URDF: {e}") from None
    return root


def _numbers(
    where: str, text: str | None, count: int | None, default: str | None = None, commas: bool = False
) -> np.ndarray:
    """The numbers of an attribute ("1 0 0"), `count` of them (any count: None)."""
    text = default if text is None else text
    if text is None:
        raise UrdfError(f"{where}: missing")
    parts = (text.replace(",", " ") if commas else text).split()
    try:
        out = np.array([float(p) for p in parts], dtype=float)
    except ValueError:
        raise UrdfError(f"{where} = {text!r}: not numbers") from None
    if count is not None and out.size != count:
        raise UrdfError(f"{where} = {text!r}: expected {count} numbers, got {out.size}")
    return out


def _number(where: str, el: ET.Element, attr: str) -> float:
    """A required number attribute of `el`."""
    text = el.get(attr)
    if text is None:
        raise UrdfError(f"{where}: <{el.tag}> has no '{attr}' attribute")
    return _float(where, f"<{el.tag} {attr}>", text)


def _maybe_number(where: str, el: ET.Element, attr: str) -> float | None:
    """An optional number attribute of `el` (None when absent)."""
    return None if el.get(attr) is None else _number(where, el, attr)


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """URDF's rpy: the rotation Rz(yaw) Ry(pitch) Rx(roll) (fixed axes x, y, z)."""
    si, sj, sk = np.sin(roll), np.sin(pitch), np.sin(yaw)
    ci, cj, ck = np.cos(roll), np.cos(pitch), np.cos(yaw)
    cc, cs, sc, ss = ci * ck, ci * sk, si * ck, si * sk
    return np.array(
        [[cj * ck, sj * sc - cs, sj * cc + ss], [cj * sk, sj * ss + cc, sj * cs - sc], [-sj, cj * si, cj * ci]]
    )


def matrix_rpy(r: np.ndarray) -> tuple[float, float, float]:
    """The inverse of rpy_matrix: (roll, pitch, yaw) of a rotation matrix."""
    cy = math.hypot(r[0, 0], r[1, 0])
    if cy > 4 * np.finfo(float).eps:
        return math.atan2(r[2, 1], r[2, 2]), math.atan2(-r[2, 0], cy), math.atan2(r[1, 0], r[0, 0])
    return math.atan2(-r[1, 2], r[1, 1]), math.atan2(-r[2, 0], cy), 0.0  # pitch at ±90°: yaw folded into roll


def _parse_origin(where: str, parent: ET.Element) -> np.ndarray | None:
    el = parent.find("origin")
    if el is None:
        return None
    t = np.eye(4)
    t[:3, 3] = _numbers(f"{where}: <origin xyz>", el.get("xyz"), 3, "0 0 0")
    t[:3, :3] = rpy_matrix(*_numbers(f"{where}: <origin rpy>", el.get("rpy"), 3, "0 0 0"))
    return t


def _parse_link(src: str, el: ET.Element) -> _Link:
    name = el.get("name")
    if not name:
        raise UrdfError(f"{src}: a <link> has no name")
    where = f"{src}: link '{name}'"
    link = _Link(name)
    inertial = el.find("inertial")
    if inertial is not None:
        mass = inertial.find("mass")
        if mass is None:
            raise UrdfError(f"{where}: <inertial> has no <mass>")
        inertia = inertial.find("inertia")
        if inertia is None:
            raise UrdfError(f"{where}: <inertial> has no <inertia>")
        i = {k: _number(where, inertia, k) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
        link.inertial = _Inertial(
            origin=_parse_origin(f"{where} <inertial>", inertial),
            mass=_number(where, mass, "value"),
            inertia=np.array(
                [[i["ixx"], i["ixy"], i["ixz"]], [i["ixy"], i["iyy"], i["iyz"]], [i["ixz"], i["iyz"], i["izz"]]],
                dtype=float,
            ),
        )
    for k, vis in enumerate(el.findall("visual")):
        vwhere = f"{where} <visual> {k + 1}"
        g = vis.find("geometry")
        shape = None if g is None else next(iter(g), None)
        if shape is None:
            raise UrdfError(f"{vwhere}: no <geometry> with a shape (box, cylinder, sphere or mesh)")
        geom = _Geometry()
        if shape.tag == "mesh":
            filename = shape.get("filename")
            if not filename:
                raise UrdfError(f"{vwhere}: <mesh> has no filename")
            s = shape.get("scale")
            scale = None if s is None else _numbers(f"{vwhere}: <mesh scale>", s, None, commas=True)
            if scale is not None and scale.size not in (1, 3):
                raise UrdfError(f"{vwhere}: <mesh scale> = {s!r}: expected 1 or 3 numbers, got {scale.size}")
            geom.mesh = _Mesh(filename, float(scale[0]) if scale is not None and scale.size == 1 else scale)
        elif shape.tag == "box":
            geom.box = _numbers(f"{vwhere}: <box size>", shape.get("size"), 3, commas=True)
        elif shape.tag == "cylinder":
            geom.cylinder = (_number(vwhere, shape, "radius"), _number(vwhere, shape, "length"))
        elif shape.tag == "sphere":
            geom.sphere = _number(vwhere, shape, "radius")
        else:
            raise UrdfError(f"{vwhere}: unknown geometry <{shape.tag}> (expected box, cylinder, sphere or mesh)")
        rgba = None
        color = vis.find("material/color")
        if color is not None:
            rgba = _numbers(f"{vwhere}: <color rgba>", color.get("rgba"), 4, "1 1 1 1")
        link.visuals.append(_Visual(origin=_parse_origin(vwhere, vis), geometry=geom, rgba=rgba))
    return link


def _parse_joint(src: str, el: ET.Element) -> _Joint:
    name = el.get("name")
    if not name:
        raise UrdfError(f"{src}: a <joint> has no name")
    where = f"{src}: joint '{name}'"
    jt = _Joint(name=name, type=el.get("type") or "")
    if not jt.type:
        raise UrdfError(f"{where}: no type (revolute, continuous, prismatic, fixed)")
    for role in ("parent", "child"):
        ref = el.find(role)
        if ref is None or not ref.get("link"):
            raise UrdfError(f"{where}: no <{role} link=...>")
        setattr(jt, role, ref.get("link"))
    jt.origin = _parse_origin(where, el)
    axis = el.find("axis")
    if axis is not None:
        jt.axis = _numbers(f"{where}: <axis xyz>", axis.get("xyz"), 3, "1 0 0")
    lim = el.find("limit")
    if lim is not None:
        jt.limit = _Limit(*(_maybe_number(where, lim, k) for k in ("lower", "upper", "velocity", "effort")))
    dyn = el.find("dynamics")
    if dyn is not None:
        jt.damping = _maybe_number(where, dyn, "damping")
        jt.friction = _maybe_number(where, dyn, "friction")
    mimic = el.find("mimic")
    if mimic is not None:
        jt.mimic = mimic.get("joint") or "?"
    return jt


def load_urdf(path, base: str | None = None, tip: str | None = None, gravity=None, check_consistency: bool = True):
    """The serial chain from link `base` (default: the root link) to link `tip`
    (default: the end of the only chain of moving joints) of a URDF file.

    The world frame is the base link's frame. Gravity defaults to [0, 0, -9.81]
    (URDF has none) unless the file carries an lwrsim gravity element.
    """
    path = Path(path)
    src = str(path)
    if not path.is_file():
        raise UrdfError(f"{path}: no such URDF file")
    root = _read_xml(path)
    if root.tag != "robot":
        raise UrdfError(f"{path}: not a readable URDF: the root element is <{root.tag}>, not <robot>")
    for tag in ("link", "joint"):
        seen: set[str | None] = set()
        for el in root.findall(tag):
            name = el.get("name")
            if name in seen:
                raise UrdfError(f"{path}: two <{tag}> elements are named {name!r}: each {tag} needs a name of its own")
            seen.add(name)
    links = {lk.name: lk for lk in (_parse_link(src, el) for el in root.findall("link"))}
    joints = [_parse_joint(src, el) for el in root.findall("joint")]
    if not links:
        raise UrdfError(f"{src}: no <link> elements")
    parent_joint: dict[str, _Joint] = {}
    children: dict[str, list[_Joint]] = {name: [] for name in links}
    for jt in joints:
        for role, link in (("parent", jt.parent), ("child", jt.child)):
            if link not in links:
                raise UrdfError(f"{src}: joint '{jt.name}': {role} link '{link}' is not a <link> of the file")
        if jt.child in parent_joint:
            raise UrdfError(
                f"{src}: link '{jt.child}' is the child of both joint '{parent_joint[jt.child].name}' and joint "
                f"'{jt.name}': the joints close a loop (a URDF must be a tree)"
            )
        parent_joint[jt.child] = jt
        children[jt.parent].append(jt)

    def ancestry(link: str) -> list:
        """Joints from `link` up to its root."""
        out = []
        while link in parent_joint:
            jt = parent_joint[link]
            out.append(jt)
            link = jt.parent
        return out

    # A loop is an error naming its links; each link is walked once (O(n) in all).
    state: dict[str, int] = {}  # 1: on the current walk, 2: reaches a root
    for start in links:
        walk, link = [], start
        while state.get(link) is None:
            state[link] = 1
            walk.append(link)
            if link not in parent_joint:
                break
            link = parent_joint[link].parent
        else:
            if state[link] == 1:  # met the current walk again: a loop
                loop = walk[walk.index(link) :]
                raise UrdfError(
                    f"{src}: links {', '.join(repr(x) for x in loop)} form a loop "
                    f"(joint '{parent_joint[loop[0]].name}')"
                )
        for lk in walk:
            state[lk] = 2
    roots = [name for name in links if name not in parent_joint]
    if base is None:
        if len(roots) != 1:
            raise UrdfError(f"{src}: several root links ({', '.join(roots)}): give base=")
        base = roots[0]
    if base not in links:
        raise UrdfError(f"{src}: base link '{base}' is not a <link> of the file (links: {_some(links)})")

    def subtree(link: str) -> list:
        out, stack = [], [link]
        while stack:
            lk = stack.pop()
            out.append(lk)
            stack.extend(jt.child for jt in children[lk])
        return out

    # Moving joints below each link, counted once from the leaves up (O(n), not O(n) per link).
    below: dict[str, int] = {}
    for lk in reversed(subtree(base)):
        below[lk] = sum((jt.type != "fixed") + below[jt.child] for jt in children[lk])

    def has_moving(link: str) -> bool:
        return below[link] > 0

    def count_moving(joint) -> int:
        return (joint.type != "fixed") + below[joint.child]

    if tip is None:
        # Follow the only branch with moving joints. Where it splits, after the chain
        # has begun, into branches of one moving joint each (a gripper's fingers),
        # the chain ends there.
        link, started = base, False
        while True:
            moving = [jt for jt in children[link] if has_moving(jt.child) or jt.type != "fixed"]
            if len(moving) > 1 and started and all(count_moving(jt) == 1 for jt in moving):
                break
            if len(moving) > 1:
                raise UrdfError(
                    f"{src}: the chain branches at link '{link}' (joints {', '.join(jt.name for jt in moving)}): "
                    "give tip= to choose a branch"
                )
            if moving:
                started = started or moving[0].type != "fixed"
                link = moving[0].child
            elif len(children[link]) == 1:
                link = children[link][0].child
            else:
                break
        tip = link
    if tip not in links:
        raise UrdfError(f"{src}: tip link '{tip}' is not a <link> of the file (links: {_some(links)})")
    up = ancestry(tip)
    path_links = [tip] + [jt.parent for jt in up]
    if base not in path_links:
        raise UrdfError(f"{src}: tip link '{tip}' is not below base link '{base}'")
    path_joints = list(reversed(up[: path_links.index(base)]))
    for jt in path_joints:
        if jt.type not in _SUPPORTED:
            raise UrdfError(
                f"{src}: joint '{jt.name}': type '{jt.type}' is not supported (revolute, continuous, prismatic, fixed)"
            )
    chain = [jt for jt in path_joints if jt.type in _MOVING]
    for jt in chain:
        if jt.mimic is not None:
            raise UrdfError(
                f"{src}: joint '{jt.name}' mimics joint '{jt.mimic}': a joint of the chain must move on its own"
            )
    if not chain:
        raise UrdfError(f"{src}: no moving joint between base link '{base}' and tip link '{tip}'")
    chain_index = {jt.name: k + 1 for k, jt in enumerate(chain)}

    # World poses at q = 0 (world = base link) and the body (1..n, 0 = static) of each link.
    pose = {base: np.eye(4)}
    body = {base: 0}
    locked = []
    for lk in subtree(base):
        if lk == base:
            continue
        jt = parent_joint[lk]
        pose[lk] = pose[jt.parent] @ _placement(src, f"joint '{jt.name}'", jt)
        b = body[jt.parent]
        if jt.name in chain_index:
            b = chain_index[jt.name]
        elif jt.type != "fixed" and b > 0:
            if jt.type not in _SUPPORTED:
                raise UrdfError(
                    f"{src}: joint '{jt.name}': type '{jt.type}' is not supported "
                    "(revolute, continuous, prismatic, fixed)"
                )
            if b == len(chain):  # beyond the chain (a gripper's fingers): carried as a payload
                locked.append(jt.name)
            else:
                raise UrdfError(
                    f"{src}: joint '{jt.name}' ({jt.type}) branches off the chain at link '{jt.parent}': "
                    f"the robot between '{base}' and '{tip}' is not a serial chain"
                )
        body[lk] = b
    if locked:
        warnings.warn(
            f"{src}: joints beyond the last joint of the chain held at q = 0 and carried by its link: "
            f"{', '.join(locked)}",
            UrdfWarning,
            stacklevel=3,
        )

    ext_joints, ext_robot = _extensions(root)
    n = len(chain)
    axes, points = [], []
    for jt in chain:
        a = jt.axis
        na = np.linalg.norm(a) if np.all(np.isfinite(a)) else math.nan
        if not np.all(np.isfinite(a)) or not na >= 1e-12:
            raise UrdfError(f"{src}: joint '{jt.name}': axis {a.tolist()} is not a direction")
        w = pose[jt.child]
        axes.append(w[:3, :3] @ (a / na))
        points.append(w[:3, 3].copy())
    tip_pose = pose[tip]
    hints = [pose[jt.child][:3, 0] for jt in chain[:-1]] + [tip_pose[:3, 0]]
    frames, near = mdh_frames(points, axes, hints)
    for j, angle in near:
        off = min(angle, math.pi - angle)
        how = (
            "taken as parallel: the model is off by about that angle"
            if off <= _PARALLEL
            else f"their common normal is far away, and the model loses relative accuracy of about {2e-16 / off**2:.0e}"
        )
        warnings.warn(
            f"{src}: the axes of joints '{chain[j].name}' and '{chain[j + 1].name}' are {off:.1e} rad from "
            f"parallel; MDH rows cannot place them to rounding: {how} (exactly parallel or clearly skew "
            "axes are placed exactly)",
            UrdfWarning,
            stacklevel=3,
        )
    base_t = frames[0].copy()
    rows, prev = [], frames[0]
    for j, f in enumerate(frames):
        rel = _inv(prev) @ f
        alpha, d, theta, r = mdh_row(rel)
        fit = np.abs(mdh_transform(alpha, d, theta, r) - rel).max()
        if fit > 1e-9 * max(1.0, np.abs(rel).max()) and not any(k == j - 1 for k, _ in near):
            raise AssertionError(f"joint {chain[j].name}: MDH frame construction failed ({fit:.1e})")  # a bug
        rows.append([0.0 if chain[j].type != "prismatic" else 1.0, alpha, d, theta, r])
        prev = f
    tool = _inv(frames[-1]) @ tip_pose

    # Inertias of each body about O_j in frame j.
    chi = np.zeros((n, PARAMS_PER_JOINT))
    for lk, b in body.items():
        if b == 0:
            continue
        inertial = links[lk].inertial
        jt = parent_joint[lk]
        if inertial is None:
            if jt.type != "fixed":
                raise UrdfError(
                    f"{src}: link '{lk}' (moved by joint '{jt.name}') has no <inertial>: its mass, "
                    "centre of mass and inertia are needed for the dynamics"
                )
            continue
        m, ic = inertial.mass, inertial.inertia
        if not (math.isfinite(m) and np.all(np.isfinite(ic))) or m < 0:
            raise UrdfError(f"{src}: link '{lk}': <inertial> has a negative or non-finite mass or inertia")
        # The robot file's bounds (lwrsim.model.robot.BOUNDS), on what the file says, before anything overflows.
        if m > BOUNDS["mass"][1]:
            raise UrdfError(f"{src}: link '{lk}': <mass value> {m:g} kg is beyond {BOUNDS['mass'][1]:g} kg")
        if np.abs(ic).max() > BOUNDS["inertia"]:
            raise UrdfError(
                f"{src}: link '{lk}': <inertia> {np.abs(ic).max():g} kg*m^2 is beyond {BOUNDS['inertia']:g} kg*m^2"
            )
        t = _inv(frames[b - 1]) @ pose[lk] @ _placement(src, f"link '{lk}' <inertial>", inertial)
        c, rot = t[:3, 3], t[:3, :3]
        j_o = rot @ ic @ rot.T + m * (c @ c * np.eye(3) - np.outer(c, c))
        row = chi[b - 1]
        row[[_P["XX"], _P["XY"], _P["XZ"], _P["YY"], _P["YZ"], _P["ZZ"]]] += j_o[[0, 0, 0, 1, 1, 2], [0, 1, 2, 1, 2, 2]]
        row[[_P["MX"], _P["MY"], _P["MZ"]]] += m * c
        row[_P["M"]] += m

    limits = np.zeros((n, 5))
    names = []
    for k, jt in enumerate(chain):
        where = f"{src}: joint '{jt.name}'"
        names.append(jt.name)
        for key, value in (("Fvl", jt.damping), ("Fcl", jt.friction)):
            v = float(value or 0.0)
            if not math.isfinite(v) or v < 0:
                raise UrdfError(
                    f"{where}: <dynamics> {'damping' if key == 'Fvl' else 'friction'} must be >= 0, got {value}"
                )
            chi[k, _P[key]] = v
        lim = jt.limit
        if jt.type == "continuous":
            q_min, q_max = -math.inf, math.inf
        else:
            if lim is None or lim.lower is None or lim.upper is None:
                raise UrdfError(f"{where}: <limit> with lower and upper is required for a {jt.type} joint")
            q_min, q_max = float(lim.lower), float(lim.upper)
            if not q_min < q_max:
                raise UrdfError(f"{where}: <limit> lower = {q_min} must be below upper = {q_max}")
        unknown = []
        vals = []
        for attr in ("velocity", "effort"):
            given = getattr(lim, attr, None) if lim is not None else None
            v = float(given) if given is not None else 0.0
            if not (math.isfinite(v) and v >= 0):
                raise UrdfError(f"{where}: <limit {attr}> must be a number >= 0 (0 or absent: unknown), got {given}")
            if v == 0:
                unknown.append(attr)
                v = math.inf
            vals.append(v)
        if unknown:
            warnings.warn(
                f"{where}: <limit> {' and '.join(unknown)} missing or 0, read as unknown (no limit)",
                UrdfWarning,
                stacklevel=3,
            )
        qdd_max = math.inf
        for key, text in ext_joints.get(jt.name, {}).items():
            if key == "qdd_max":
                qdd_max = _float(where, f"lwrsim:joint {key}", text)
            elif key in ("Ia", "Fvm", "Fcm", "offm", "offl"):
                chi[k, _P[key]] = _float(where, f"lwrsim:joint {key}", text)
            else:
                raise UrdfError(
                    f"{where}: lwrsim:joint attribute '{key}' is unknown (expected Ia, Fvm, Fcm, offm, offl, qdd_max)"
                )
        limits[k] = [q_min, q_max, vals[0], qdd_max, vals[1]]

    for k, jt in enumerate(chain):
        where = f"{src}: joint '{jt.name}' (link '{jt.child}' and what is fixed to it)"
        if not chi[k, _P["M"]] > 0:
            raise UrdfError(f"{where}: total mass must be > 0, got {chi[k, _P['M']]}")
        try:  # the robot file's bounds on the merged joint
            _check_bounds(_Ctx(where), dict(zip(PARAM_NAMES, chi[k])))
        except RobotFileError as e:
            raise UrdfError(str(e)) from None
        if check_consistency:
            problem = inertia_check(chi[k]).problem()
            if problem:
                raise UrdfError(f"{where}: physically inconsistent inertia: {problem}")

    if gravity is None:
        gravity = [0.0, 0.0, -9.81]
        if "gravity" in ext_robot:
            parts = ext_robot["gravity"].split()
            if len(parts) != 3:
                raise UrdfError(f"{src}: lwrsim:gravity xyz must be 3 numbers, got {ext_robot['gravity']!r}")
            gravity = [_float(src, "lwrsim:gravity xyz", x) for x in parts]
    gravity = np.asarray(gravity, dtype=float)
    if gravity.shape != (3,) or not np.all(np.isfinite(gravity)):
        raise UrdfError(f"{src}: gravity must be 3 finite numbers, got {gravity.tolist()}")

    visuals = _visuals(links, body, pose, frames, base_t, path, src)
    model = _Model(root.get("name") or path.stem, names, np.array(rows), chi.ravel(), limits, gravity, base_t, tool)
    info = RobotInfo(
        description=ext_robot.get("description", f"from {path.name}, links '{base}' to '{tip}'"),
        source=src,
        urdf={"base": base, "tip": tip, "links": {lk: b for lk, b in body.items()}},
        urdf_visuals=tuple(visuals),
    )
    return Robot._build(model, info)


def _visuals(links, body, pose, frames, base_t, path: Path, src: str) -> list[dict]:
    """Each <visual> of the robot's links: the body it moves with (0: fixed to the
    world, placed in frame 0), its placement in that MDH frame and its geometry.
    A mesh file that cannot be found is a warning: it is never needed for the
    dynamics."""
    out: list[dict] = []
    missing: dict[str, str] = {}
    for lk, b in body.items():
        frame = base_t if b == 0 else frames[b - 1]
        for vis in links[lk].visuals or []:
            geom = vis.geometry
            item = {"link": lk, "body": b, "origin": _inv(frame) @ pose[lk] @ _origin(vis)}
            if geom is None:
                continue
            if geom.mesh is not None:
                item["mesh"] = geom.mesh.filename
                scale = geom.mesh.scale
                item["scale"] = np.broadcast_to(np.asarray(1.0 if scale is None else scale, dtype=float), 3).copy()
                found = _resolve_mesh(geom.mesh.filename, path.parent)
                item["file"] = str(found) if found else None
                if found is None:
                    missing.setdefault(lk, geom.mesh.filename)
            elif geom.box is not None:
                item["box"] = geom.box
            elif geom.cylinder is not None:
                item["cylinder"] = geom.cylinder
            elif geom.sphere is not None:
                item["sphere"] = geom.sphere
            else:
                continue
            if vis.rgba is not None:
                item["rgba"] = vis.rgba
            out.append(item)
    if missing:
        first = next(iter(missing.items()))
        warnings.warn(
            f"{src}: the meshes of {_some(repr(lk) for lk in missing)} are not found (link '{first[0]}': "
            f"{first[1]!r}); kept as references, the dynamics do not need them",
            UrdfWarning,
            stacklevel=4,
        )
    return out


# --- writing ----------------------------------------------------------------------------


def _num(x: float) -> str:
    return repr(float(x))  # shortest text that reads back to the same double


def write_urdf(robot, path, force: bool = False) -> Path:
    """Writes `robot` as a URDF file: links 'base' (the world), one per joint
    (named after the joint, at its MDH frame) and 'tool' (at the tool point);
    the base transform folded into the first joint's placement. Returns the path.
    The file is written whole or not at all (lwrsim.output.writer); an existing file is
    replaced only with force=True."""
    from ..output.writer import output_files

    path = Path(path)
    n = robot.dof
    chi = robot.parameters().reshape(n, PARAMS_PER_JOINT)
    names = robot.joint_names
    link_names = [f"link_{nm}" for nm in names]
    visuals: dict[int, list[dict]] = {}
    for v in robot.info.urdf_visuals:
        visuals.setdefault(v["body"], []).append(v)
    root = ET.Element("robot", {"name": robot.name, "xmlns:lwrsim": NS})
    base = ET.SubElement(root, "link", name="base")
    _write_visuals(base, visuals.get(0, []), robot.base)
    joints = []
    for j in range(n):
        sigma, alpha, d, theta, r = robot.mdh[j]
        place = mdh_transform(alpha, d, theta, r)
        if j == 0:
            place = robot.base @ place
        m = chi[j, _P["M"]]
        if not m > 0:
            raise RobotFileError(f"joint {j + 1} ({names[j]}): URDF needs a link mass > 0, got {m}")
        c, ic = _core.inertia_at_com(chi[j])
        link = ET.SubElement(root, "link", name=link_names[j])
        inertial = ET.SubElement(link, "inertial")
        ET.SubElement(inertial, "origin", xyz=_nums(c), rpy="0.0 0.0 0.0")
        ET.SubElement(inertial, "mass", value=_num(m))
        ET.SubElement(
            inertial,
            "inertia",
            {
                k: _num(ic[a, b])
                for k, (a, b) in (
                    ("ixx", (0, 0)),
                    ("ixy", (0, 1)),
                    ("ixz", (0, 2)),
                    ("iyy", (1, 1)),
                    ("iyz", (1, 2)),
                    ("izz", (2, 2)),
                )
            },
        )
        _write_visuals(link, visuals.get(j + 1, []))
        revolute = sigma == 0
        q_min, q_max = robot.q_min[j], robot.q_max[j]
        finite = math.isfinite(q_min) and math.isfinite(q_max)
        if not finite and not revolute:
            raise RobotFileError(f"joint {j + 1} ({names[j]}): URDF needs finite position limits for a prismatic joint")
        kind = "prismatic" if not revolute else ("revolute" if finite else "continuous")
        # URDF has no "unknown": 0 stands for it and is read back as unknown.
        qd, tau = (x if math.isfinite(x) else 0.0 for x in (robot.qd_max[j], robot.tau_max[j]))
        limit = {"effort": _num(tau), "velocity": _num(qd)}
        if finite:
            limit.update(lower=_num(q_min), upper=_num(q_max))
        # What URDF has no element for, in the lwrsim extension.
        ext = {key: _num(chi[j, _P[key]]) for key in ("Ia", "Fvm", "Fcm", "offm", "offl")}
        if math.isfinite(robot.qdd_max[j]):
            ext["qdd_max"] = _num(robot.qdd_max[j])
        joints.append(
            (
                names[j],
                kind,
                "base" if j == 0 else link_names[j - 1],
                link_names[j],
                place,
                [
                    ("axis", {"xyz": "0.0 0.0 1.0"}),
                    ("limit", limit),
                    ("dynamics", {"damping": _num(chi[j, _P["Fvl"]]), "friction": _num(chi[j, _P["Fcl"]])}),
                    ("lwrsim:joint", ext),
                ],
            )
        )
    ET.SubElement(root, "link", name="tool")
    joints.append(("tool_joint", "fixed", link_names[-1], "tool", robot.tool, []))
    for name, kind, parent, child, place, parts in joints:
        el = ET.SubElement(root, "joint", name=name, type=kind)
        ET.SubElement(el, "parent", link=parent)
        ET.SubElement(el, "child", link=child)
        _write_origin(el, place)
        for tag, attrs in parts:
            ET.SubElement(el, tag, attrs)
    ET.SubElement(root, "lwrsim:gravity", xyz=_nums(robot.gravity_vector))
    if robot.description:
        ET.SubElement(root, "lwrsim:description").text = robot.description
    ET.indent(root)
    with output_files([path], force) as (tmp,):  # whole or not at all; an existing file only with force
        ET.ElementTree(root).write(tmp, xml_declaration=True, encoding="utf-8")
    return path


def _nums(xs) -> str:
    return " ".join(_num(x) for x in xs)


def _write_origin(parent: ET.Element, t: np.ndarray) -> None:
    ET.SubElement(parent, "origin", xyz=_nums(t[:3, 3]), rpy=_nums(matrix_rpy(t[:3, :3])))


def _write_visuals(link: ET.Element, items: list[dict], frame: np.ndarray | None = None) -> None:
    """The <visual> elements of a link, mesh references written as they are."""
    for v in items:
        vis = ET.SubElement(link, "visual", name=v["link"])
        geom = ET.SubElement(vis, "geometry")
        if "mesh" in v:
            ET.SubElement(geom, "mesh", filename=v["mesh"], scale=_nums(v["scale"]))
        elif "box" in v:
            ET.SubElement(geom, "box", size=_nums(v["box"]))
        elif "cylinder" in v:
            ET.SubElement(geom, "cylinder", radius=_num(v["cylinder"][0]), length=_num(v["cylinder"][1]))
        else:
            ET.SubElement(geom, "sphere", radius=_num(v["sphere"]))
        _write_origin(vis, v["origin"] if frame is None else frame @ v["origin"])
        if "rgba" in v:
            mat = ET.SubElement(vis, "material", name=f"{v['link']}_color")
            ET.SubElement(mat, "color", rgba=_nums(v["rgba"]))
