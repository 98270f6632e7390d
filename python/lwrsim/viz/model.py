"""The arm's visual geometry in the MJCF: cylindrical links and rounded joint
housings of an LWR 4's proportions (about 0.12 m across for its 1.2 m reach),
sized from the MDH table for any other robot, or the robot file's meshes.

Every visual geom is massless and contact-free (contype = conaffinity = 0,
mass 0, and the compiler takes no inertia from geometry), in group 1, so the
dynamics are exactly those of the <inertial> elements."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from ..errors import LwrsimError

ORANGE = "1.0 0.40 0.0 1"  # the LWR's links
GREY = "0.62 0.63 0.65 1"  # joint rings, base, flange
DARK = "0.25 0.25 0.27 1"
VISUAL_GROUP = "1"


class MeshFileError(LwrsimError, ValueError):
    """A mesh file named in a robot file that cannot be read."""


def _f(x: float) -> str:
    return repr(float(x))


def _vec(v) -> str:
    return " ".join(_f(x) for x in v)


def link_radius(reach: float) -> float:
    """Housing radius from the arm's reach (base, link lengths and tool): 0.06 m,
    an LWR 4's 0.12 m across, for its 0.79 m from shoulder to flange."""
    return min(max(reach / 13.2, 0.005), 0.1)


def _geom(parent, group: str = VISUAL_GROUP, **attrs) -> ET.Element:
    return ET.SubElement(parent, "geom", contype="0", conaffinity="0", mass="0", group=group, **attrs)


def add_assets(root: ET.Element, robot) -> None:
    """<asset> meshes for the links whose robot file names one (checked here:
    a missing file is an error naming the link and the path)."""
    meshes = getattr(robot, "visual_meshes", None) or []
    asset = ET.SubElement(root, "asset")
    # A light sky and a checkered floor: the arm reads against them in a still.
    ET.SubElement(
        asset,
        "texture",
        name="sky",
        type="skybox",
        builtin="gradient",
        rgb1="0.93 0.95 0.98",
        rgb2="0.62 0.68 0.76",
        width="64",
        height="64",
    )
    ET.SubElement(
        asset,
        "texture",
        name="floor",
        type="2d",
        builtin="checker",
        rgb1="0.80 0.80 0.80",
        rgb2="0.72 0.72 0.72",
        width="64",
        height="64",
    )
    ET.SubElement(asset, "material", name="floor", texture="floor", texrepeat="8 8", reflectance="0.05")
    for j, mesh in enumerate(meshes):
        if not mesh:
            continue
        path = Path(mesh["file"])
        if not path.is_file():
            raise MeshFileError(
                f"{robot.source}: joint {j + 1} ({robot.joint_names[j]}): visual mesh file {path} not found"
            )
        ET.SubElement(asset, "mesh", name=f"mesh_link{j + 1}", file=str(path.resolve()), scale=_vec(mesh["scale"]))


def reach_of(robot) -> float:
    """Sum of the link lengths (frame origin to origin, and the tool), m."""
    from .. import _core

    ends = [_core.mdh_transform(a, d, th, r)[:3, 3] for _, a, d, th, r in robot.mdh[1:]] + [robot.tool[:3, 3]]
    return sum(float(np.linalg.norm(e)) for e in ends) + float(np.linalg.norm(robot.base[:3, 3]))


def floor_height(robot, reach: float | None = None) -> float:
    """The floor's z (world): under the base, as far as the base is above z = 0;
    where frame 0 is the world's origin, a pedestal of 0.39 of the reach
    (0.31 m for an LWR, the height of its shoulder above its mounting)."""
    reach = reach_of(robot) if reach is None else reach
    z0 = float(robot.base[2, 3])
    return 0.0 if z0 > 0.05 * reach else z0 - 0.393 * reach


def add_base(world: ET.Element, robot, radius: float, reach: float) -> None:
    """A pedestal under frame 0 down to the floor, and the floor."""
    base_p = robot.base[:3, 3]
    floor_z = floor_height(robot, reach)
    h = max(float(base_p[2]) - floor_z, radius)
    size = 2.0 * max(reach, 0.5)
    _geom(
        world,
        name="floor",
        type="plane",
        pos=_vec([base_p[0], base_p[1], floor_z]),
        size=_vec([size, size, 0.05]),
        material="floor",
        rgba="1 1 1 1",
        group="2",
    )
    _geom(
        world,
        group="2",
        name="base",
        type="cylinder",
        pos=_vec(np.asarray(base_p) - [0, 0, h / 2]),
        size=_vec([1.2 * radius, h / 2]),
        rgba=DARK,
    )


def add_link(body: ET.Element, robot, j: int, end, radius: float) -> None:
    """Link j's visuals in its own body frame: a rounded housing about the joint
    axis (frame j's z), and a cylinder from the joint to the next frame's origin."""
    meshes = getattr(robot, "visual_meshes", None) or []
    if j < len(meshes) and meshes[j]:
        m = meshes[j]
        _geom(
            body,
            name=f"link{j + 1}",
            type="mesh",
            mesh=f"mesh_link{j + 1}",
            pos=_vec(m["pos"]),
            euler=_vec(m["rotation"]),
            rgba=m["rgba"],
        )
        return
    r = radius
    # Housing: a capsule along the joint axis, a grey ring around its middle.
    _geom(
        body,
        name=f"link{j + 1}",
        type="capsule",
        fromto=_vec([0, 0, -0.55 * r, 0, 0, 0.55 * r]),
        size=_f(r),
        rgba=ORANGE,
    )
    _geom(body, name=f"ring{j + 1}", type="cylinder", pos="0 0 0", size=_vec([1.04 * r, 0.18 * r]), rgba=GREY)
    end = np.asarray(end, dtype=float)
    length = float(np.linalg.norm(end))
    if length > 1e-6:
        _geom(
            body, name=f"segment{j + 1}", type="cylinder", fromto=_vec([0, 0, 0, *end]), size=_f(0.88 * r), rgba=ORANGE
        )


def add_flange(body: ET.Element, tool_p, radius: float) -> None:
    """The last link, from frame n to the tool point (a link like the others
    where it is long), ending in a grey flange disk."""
    tool_p = np.asarray(tool_p, dtype=float)
    length = float(np.linalg.norm(tool_p))
    if length > 1e-6:
        u = tool_p / length
        if length > 1.5 * radius:
            _geom(
                body,
                name="segment_tool",
                type="cylinder",
                fromto=_vec([0, 0, 0, *tool_p]),
                size=_f(0.88 * radius),
                rgba=ORANGE,
            )
        start = tool_p - u * min(0.3 * radius, length)
        _geom(body, name="flange", type="cylinder", fromto=_vec([*start, *tool_p]), size=_f(0.6 * radius), rgba=GREY)
    else:
        _geom(body, name="flange", type="sphere", size=_f(0.55 * radius), rgba=GREY)


def parse_visual(ctx, table: dict, robot_dir: Path) -> dict:
    """A joint's [joints.visual] table: mesh (path, relative to the robot file),
    optional scale (number or 3), pos (m), rotation_deg (xyz Euler), rgba."""
    allowed = {"mesh", "scale", "pos", "rotation_deg", "rgba"}
    for key in table:
        if key not in allowed:
            raise ctx.error(f"visual.{key}", f"unknown field (expected one of: {', '.join(sorted(allowed))})")
    mesh = table.get("mesh")
    if not isinstance(mesh, str) or not mesh:
        raise ctx.error("visual.mesh", "expected the path of an STL or OBJ file")
    if Path(mesh).suffix.lower() not in (".stl", ".obj"):
        raise ctx.error("visual.mesh", f"expected an .stl or .obj file, got {mesh!r}")
    path = Path(mesh) if Path(mesh).is_absolute() else robot_dir / mesh

    def vec(key, n, default):
        v = table.get(key, default)
        if isinstance(v, (int, float)) and not isinstance(v, bool) and key == "scale":
            v = [v] * 3
        if (
            not isinstance(v, list)
            or len(v) != n
            or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v)
        ):
            raise ctx.error(f"visual.{key}", f"expected {n} finite numbers, got {v!r}")
        return [float(x) for x in v]

    scale = vec("scale", 3, [1.0, 1.0, 1.0])
    pos = vec("pos", 3, [0.0, 0.0, 0.0])
    rot = [math.radians(x) for x in vec("rotation_deg", 3, [0.0, 0.0, 0.0])]
    rgba = vec("rgba", 4, [0.93, 0.45, 0.05, 1.0])
    return {"file": str(path), "scale": scale, "pos": pos, "rotation": rot, "rgba": _vec(rgba)}
