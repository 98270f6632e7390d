"""The arm's visual model as plain shapes for the browser's 3-D views (the lab
page and the report): the geoms `lwrsim.viz.model` writes into the MJCF (the
links, joint housings, rings, flange and pedestal the videos show), read back
from that same code as cylinders, capsules and spheres in their body frames.

A link whose robot file names a mesh is drawn as the default housing and
segment here (the browser views carry no mesh files)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from types import SimpleNamespace

import numpy as np

from . import model as visual


def _floats(s: str | None) -> list[float]:
    return [float(x) for x in s.split()] if s else []


def _shape(geom: ET.Element, body: int) -> dict | None:
    """One geom as {body, kind, a, b, r, rgb}: a segment a→b (body frame) and a
    radius; None for the floor plane (the views draw their own floor)."""
    kind = geom.get("type", "sphere")
    size = _floats(geom.get("size"))
    rgb = _floats(geom.get("rgba"))[:3] or [0.85, 0.55, 0.15]
    pos = np.array(_floats(geom.get("pos")) or [0.0, 0.0, 0.0])
    if kind == "plane":
        return None
    if geom.get("fromto"):
        ft = _floats(geom.get("fromto"))
        a, b = ft[:3], ft[3:]
    elif kind == "cylinder":  # along the body's z, half-length size[1], at pos
        a, b = (pos - [0, 0, size[1]]).tolist(), (pos + [0, 0, size[1]]).tolist()
    else:
        a = b = pos.tolist()
    if kind not in ("cylinder", "capsule", "sphere"):
        return None
    return {
        "body": body,
        "kind": kind,
        "a": [float(x) for x in a],
        "b": [float(x) for x in b],
        "r": float(size[0]),
        "rgb": [float(x) for x in rgb],
    }


def arm_shapes(robot) -> dict:
    """The visual model of `robot` for the browser: "shapes" (body -1: the world,
    body j: frame j + 1, whose world transform the view is given), the floor's z,
    and a centre and size that frame the arm."""
    mdh = np.asarray(robot.mdh)
    n = robot.dof
    from .. import _core

    fixed = [_core.mdh_transform(a, d, th, r) for _, a, d, th, r in mdh]
    ends = [fixed[j + 1][:3, 3] for j in range(n - 1)] + [np.asarray(robot.tool)[:3, 3]]
    reach = visual.reach_of(robot)
    radius = visual.link_radius(reach)
    plain = SimpleNamespace(visual_meshes=None)  # the default shapes where a mesh is named
    world = ET.Element("worldbody")
    visual.add_base(world, robot, radius, reach)
    shapes = [s for g in world.iter("geom") if (s := _shape(g, -1))]
    for j in range(n):
        body = ET.Element("body")
        visual.add_link(body, plain, j, ends[j] if j < n - 1 else np.zeros(3), radius)
        if j == n - 1:
            visual.add_flange(body, np.asarray(robot.tool)[:3, 3], radius)
        shapes += [s for g in body.iter("geom") if (s := _shape(g, j))]
    base = np.asarray(robot.base)[:3, 3]
    floor = visual.floor_height(robot, reach)
    centre = [float(base[0]), float(base[1]), float(floor + 0.5 * (reach + base[2] - floor))]
    return {
        "shapes": shapes,
        "floor_z": float(floor),
        "centre": centre,
        "size": float(max(reach, 0.3)),
        "radius": float(radius),
    }


def frames(robot, q: np.ndarray) -> np.ndarray:
    """(N, n, 12) world transforms of frames 1..n for the N joint vectors q:
    rotation (9, row-major) and origin, by the MDH chain from the base (the
    core's `mdh_transform`), the bodies `arm_shapes` places its shapes in."""
    from .. import _core

    q = np.atleast_2d(np.asarray(q, dtype=float))
    mdh = np.asarray(robot.mdh)
    out = np.empty((len(q), robot.dof, 12))
    for k, qk in enumerate(q):
        t = np.asarray(robot.base, dtype=float)
        for j, (sigma, a, d, th, r) in enumerate(mdh):
            t = t @ (
                _core.mdh_transform(a, d, th + qk[j], r) if sigma == 0 else _core.mdh_transform(a, d, th, r + qk[j])
            )
            out[k, j, :9] = t[:3, :3].ravel()
            out[k, j, 9:] = t[:3, 3]
    return out


__all__ = ["arm_shapes", "frames"]
