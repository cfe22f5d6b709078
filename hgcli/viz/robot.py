"""The robot in the viewer: link geometry read from the MJCF, logged once as static data, and
the bodies posed by Pinocchio's frame placements
(:meth:`hgcli.kinematics.Kinematics.frame_placements`).

Each body's capsules and cylinders are logged in the body's own frame under
``world/robot/<body>``; the body's pose (base frame) is a ``Transform3D`` on that entity, so a
pose update moves its geometry. The MJCF's tool body is a placeholder the simulation rewrites;
here the tool is drawn as a cylinder from the flange to the TCP of the tool config.
"""

from __future__ import annotations

import logging
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from hgcli.config import ToolConfig
from hgcli.errors import KinematicsError
from hgcli.robot_model import default_model_path
from hgcli.viz import scene
from hgcli.viz.frames import matrices_to_xyzw

log = logging.getLogger(__name__)

Array = NDArray[np.float64]
TOOL_BODY = "tool"


class Primitive(NamedTuple):
    """A capsule or cylinder between two points of its body's frame.

    Attributes:
        kind: "capsule" (the points are the cap centres) or "cylinder" (the flat faces).
        start, end: end points in the body frame [m]. radius: [m]. rgba: colour, 0..1.
    """

    kind: str
    start: Array
    end: Array
    radius: float
    rgba: tuple[float, float, float, float]


class BodyGeometry(NamedTuple):
    """The primitives drawn for one body of the model."""

    body: str
    primitives: tuple[Primitive, ...]


def read_geometry(model_path: Path | None = None) -> tuple[BodyGeometry, ...]:
    """Capsules and cylinders of every body of the MJCF, in body order.

    Geoms given by ``fromto`` or by ``pos``/``size`` along the body z axis are read; planes,
    meshes and other types are skipped. The colour is the geom's, its class default's, or the
    model's default geom colour.

    Raises:
        KinematicsError: the file cannot be read.
    """
    path = model_path or default_model_path()
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as err:
        raise KinematicsError(f"cannot read robot model {path}: {err}") from err
    default_rgba = (0.7, 0.7, 0.7, 1.0)
    for geom in root.iterfind("default/geom"):
        if geom.get("rgba"):
            default_rgba = _rgba(geom.get("rgba", ""))
    bodies: list[BodyGeometry] = []
    for body in root.iter("body"):
        prims = []
        for geom in body.findall("geom"):
            prim = _primitive(geom, default_rgba)
            if prim is not None:
                prims.append(prim)
        bodies.append(BodyGeometry(body.get("name", f"body{len(bodies)}"), tuple(prims)))
    return tuple(bodies)


def _rgba(text: str) -> tuple[float, float, float, float]:
    r, g, b, a = (float(v) for v in text.split())
    return (r, g, b, a)


def _primitive(geom: ET.Element, default_rgba: tuple[float, ...]) -> Primitive | None:
    kind = geom.get("type", "sphere")
    if kind not in ("capsule", "cylinder"):
        return None
    size = [float(v) for v in geom.get("size", "0").split()]
    rgba_text = geom.get("rgba")
    rgba = _rgba(rgba_text) if rgba_text else default_rgba
    if geom.get("fromto"):
        v = np.array([float(x) for x in geom.get("fromto", "").split()])
        start, end = v[:3], v[3:]
    elif len(size) >= 2 and not geom.get("quat"):
        centre = np.array([float(x) for x in geom.get("pos", "0 0 0").split()])
        half = np.array([0.0, 0.0, size[1]])
        start, end = centre - half, centre + half
    else:
        log.debug("skipping geom %s: only fromto or z-aligned geoms are drawn", geom.attrib)
        return None
    return Primitive(kind, start, end, size[0], tuple(rgba))  # type: ignore[arg-type]


def with_tool(geometry: tuple[BodyGeometry, ...], tool: ToolConfig) -> tuple[BodyGeometry, ...]:
    """The geometry with the tool body drawn from the flange to the tool's TCP."""
    out = []
    for body in geometry:
        if body.body == TOOL_BODY:
            radius = body.primitives[0].radius if body.primitives else 0.03
            rgba = body.primitives[0].rgba if body.primitives else (0.2, 0.5, 0.9, 1.0)
            tcp = np.asarray(tool.tcp.position, dtype=float)
            body = BodyGeometry(TOOL_BODY, (Primitive("cylinder", np.zeros(3), tcp, radius,
                                                      rgba),))
        out.append(body)
    return tuple(out)


def z_to(direction: Array) -> Array:
    """Quaternion (x, y, z, w) of the shortest rotation taking +z to ``direction``."""
    d = np.asarray(direction, dtype=float)
    d = d / np.linalg.norm(d)
    z = np.array([0.0, 0.0, 1.0])
    c = float(z @ d)
    if c < -1.0 + 1e-12:
        return np.array([1.0, 0.0, 0.0, 0.0])
    axis = np.cross(z, d)
    q = np.array([axis[0], axis[1], axis[2], 1.0 + c])
    return q / np.linalg.norm(q)


def log_model(rec: Any, geometry: tuple[BodyGeometry, ...], tool: ToolConfig) -> None:
    """Log the robot's geometry, the TCP axes and the tool's centre of mass, once, static."""
    import rerun as rr

    rec.log(scene.WORLD, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    for body in geometry:
        for kind in ("capsule", "cylinder"):
            prims = [p for p in body.primitives if p.kind == kind]
            if not prims:
                continue
            lengths = [float(np.linalg.norm(p.end - p.start)) for p in prims]
            quats = [z_to(p.end - p.start) for p in prims]
            radii = [p.radius for p in prims]
            colors = [tuple(int(round(255 * c)) for c in p.rgba) for p in prims]
            path = f"{scene.body_path(body.body)}/{kind}s"
            arch: Any
            if kind == "capsule":
                arch = rr.Capsules3D(lengths=lengths, radii=radii,
                                     translations=[p.start for p in prims],
                                     quaternions=[rr.Quaternion(xyzw=q) for q in quats],
                                     colors=colors)
            else:
                arch = rr.Cylinders3D(lengths=lengths, radii=radii,
                                      centers=[(p.start + p.end) / 2 for p in prims],
                                      quaternions=[rr.Quaternion(xyzw=q) for q in quats],
                                      colors=colors)
            rec.log(path, arch, static=True)
    com_in_flange = tool.sensor.matrix() @ np.append(np.asarray(tool.com, dtype=float), 1.0)
    rec.log(scene.TOOL_COM, rr.Points3D([com_in_flange[:3]], radii=0.012,
                                        colors=[(255, 230, 0)],
                                        labels=[f"CoM {tool.mass:g} kg"]), static=True)
    rec.log(scene.TCP, rr.TransformAxes3D(0.08), static=True)
    rec.log(scene.SENSOR, rr.TransformAxes3D(0.04), static=True)


def body_names(geometry: tuple[BodyGeometry, ...]) -> list[str]:
    return [b.body for b in geometry]


def body_poses(kinematics: Any, q_rows: Array, bodies: list[str]) -> Array:
    """Poses (N x B x 4 x 4, base frame) of the bodies at each row of joint positions."""
    return np.stack([kinematics.frame_placements(q, bodies) for q in np.atleast_2d(q_rows)])


def log_body_poses(rec: Any, times: NDArray[Any], q_rows: Array, kinematics: Any,
                   bodies: list[str], timeline: str = scene.TIME,
                   ticks: NDArray[np.int64] | None = None) -> None:
    """Send the bodies' poses at ``times`` [s] (or sequence numbers on ``POSE``) in columns,
    also at the control ``ticks`` when given."""
    import rerun as rr

    if len(times) == 0:
        return
    poses = body_poses(kinematics, q_rows, bodies)
    index = (rr.TimeColumn(timeline, duration=times) if timeline == scene.TIME
             else rr.TimeColumn(timeline, sequence=np.asarray(times, dtype=np.int64)))
    indexes = [index]
    if ticks is not None:
        indexes.append(rr.TimeColumn(scene.TICK, sequence=np.asarray(ticks, dtype=np.int64)))
    for b, body in enumerate(bodies):
        T = poses[:, b]
        rec.send_columns(scene.body_path(body), indexes=indexes,
                         columns=rr.Transform3D.columns(
                             translation=T[:, :3, 3], quaternion=matrices_to_xyzw(T[:, :3, :3])))
