"""Where the viewer puts things: floor, feet, base of support and the overlays' poses.

Pure geometry (numpy, no meshcat), in the model's world frame: the chain moves in the
x-z plane (its joints turn about y; positive angles lean it toward +x), z up, origin
at the ankle joint O on the floor. Nothing here depends on the number of links: the
body's extent comes from its visuals, the overlays from whole-body quantities (centre
of mass, floor reaction, centre of pressure, base of support). Lengths in m, forces
in N. Overlays are drawn in the motion plane just in front of the body (y =
``overlay_y`` < 0) so the default camera, which looks along +y, sees them.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..errors import ParameterError, ShapeError

__all__ = ["SceneLayout", "FOOT_LENGTH_FRACTION", "FOOT_BREADTH_FRACTION",
           "visual_geometry", "overlay_poses", "grf_rotation", "weight"]

#: Foot length and breadth as fractions of body height (Drillis & Contini, in
#: Winter, Biomechanics and Motor Control of Human Movement, Fig. 4.1).
FOOT_LENGTH_FRACTION = 0.152
FOOT_BREADTH_FRACTION = 0.055


def visual_geometry(model):
    """The URDF's visual ``pin.GeometryModel`` of ``model`` (``model.urdf`` is the XML)."""
    if not getattr(model, "urdf", None):
        raise ParameterError(f"model {getattr(model, 'name', model)!r} has no URDF string to draw")
    # load_urdf made every mesh an absolute path inside the URDF's folder (or its package);
    # a missing or unreadable one is one line here, not hpp-fcl's exception and stderr lines
    from lxml import etree

    from ..body.validation import _stderr_captured

    if "<mesh" in model.urdf:
        for mesh in etree.fromstring(model.urdf.encode()).iter("mesh"):
            name = mesh.get("filename", "")
            if not (os.path.isabs(name) and os.path.isfile(name)):
                raise ParameterError(f"model {model.name!r}: mesh {name!r} is not a file; the viewer "
                                     "cannot draw it")
    with _stderr_captured() as said:
        try:
            return pin.buildGeomFromUrdfString(model.pin_model, model.urdf, pin.GeometryType.VISUAL)
        except Exception as exc:  # hpp-fcl / assimp: ValueError, RuntimeError with their own text
            failure = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    raise ParameterError(f"model {model.name!r}: the viewer cannot read its visuals ({failure}"
                         + (f"; {said().strip().splitlines()[0]}" if said().strip() else "") + ")")


def _upright_extent(model, geom_model):
    """(top z, half depth along y, half width along x) of the visuals at q = 0, m."""
    data = model.pin_model.createData()
    gdata = geom_model.createData()
    q0 = pin.neutral(model.pin_model)
    pin.forwardKinematics(model.pin_model, data, q0)
    pin.updateGeometryPlacements(model.pin_model, data, geom_model, gdata)
    top, half_y, half_x = 0.0, 0.0, 0.0
    for obj, M in zip(geom_model.geometryObjects, gdata.oMg):
        g = obj.geometry
        g.computeLocalAABB()
        corners = np.array([[a, b, c] for a in (g.aabb_local.min_[0], g.aabb_local.max_[0])
                            for b in (g.aabb_local.min_[1], g.aabb_local.max_[1])
                            for c in (g.aabb_local.min_[2], g.aabb_local.max_[2])])
        world = corners @ M.rotation.T + M.translation
        top = max(top, world[:, 2].max())
        half_y = max(half_y, np.abs(world[:, 1]).max())
        half_x = max(half_x, np.abs(world[:, 0]).max())
    return float(top), float(half_y), float(half_x)


def weight(pin_model):
    """m g of the moving bodies, N, from the Pinocchio model (inertias and gravity)."""
    mass = sum(I.mass for I in pin_model.inertias[1:])  # a fixed base's mass sits in the universe
    return float(mass * np.linalg.norm(pin_model.gravity.linear))


@dataclass(frozen=True)
class SceneLayout:
    """Sizes and places of the scene around a model (m; ``force_scale`` in m/N).

    Attributes
    ----------
    body_height : float
        Top of the visuals standing upright.
    feet : tuple of (float, float)
        (x_min, x_max) of each foot on the floor, m along x from the ankle O.
    foot_depth, foot_height : float
        Extent of the foot boxes along y and z.
    foot_y : float
        y of the feet's centres.
    overlay_y : float
        y of the motion plane the overlays are drawn in (in front of the body).
    force_scale : float
        Arrow length per newton of floor reaction.
    weight : float
        m g, N (the floor reaction when standing still).
    """

    body_height: float
    feet: tuple
    foot_depth: float
    foot_height: float
    foot_y: float
    overlay_y: float
    force_scale: float
    weight: float

    @classmethod
    def from_model(cls, model, geom_model=None, force_scale=None):
        """Layout from the model's visuals and what it says about its base of support.

        The base of support is ``model.base_of_support`` ((x_min, x_max) m, e.g. heel to
        toe in the sagittal plane) when the model has one: one foot spanning it.
        Otherwise two feet of Drillis & Contini's proportions, centred ``stance_width``
        apart (the description's, else the visuals' width): the frontal-plane stance.
        ``force_scale`` defaults to an arrow 0.4 body heights long for the body weight.
        """
        geom_model = geom_model if geom_model is not None else visual_geometry(model)
        top, half_y, half_x = _upright_extent(model, geom_model)
        height = top if top > 0 else 1.0
        w = weight(model.pin_model)
        if force_scale is None:
            force_scale = 0.4 * height / w
        elif not (np.isfinite(force_scale) and force_scale > 0):
            raise ParameterError(f"force_scale must be a finite number > 0 m/N, got {force_scale!r}")
        foot_length, foot_breadth = FOOT_LENGTH_FRACTION * height, FOOT_BREADTH_FRACTION * height
        bos = getattr(model, "base_of_support", None)
        visual = getattr(getattr(model, "description", None), "visual", None)
        spec = getattr(model, "spec", None)
        if bos is None and getattr(spec, "plane", None) == "sagittal":  # one foot, heel to toe
            bos = spec.base_of_support
        if bos is not None:
            x0, x1 = (float(b) for b in bos)
            if not (np.isfinite(x0) and np.isfinite(x1) and x0 < x1):
                raise ParameterError(f"base_of_support must be (x_min, x_max) with x_min < x_max, "
                                     f"finite, m; got {tuple(bos)!r}")
            feet, depth, foot_y = ((x0, x1),), foot_breadth, 0.0
        else:
            stance = float(visual["stance_width"]) if visual is not None else 2.0 * half_x
            feet = tuple((c - 0.5 * foot_breadth, c + 0.5 * foot_breadth) for c in (-0.5 * stance, 0.5 * stance))
            # the ankle O sits a quarter foot length behind the feet's centres
            depth, foot_y = foot_length, -0.25 * foot_length
        return cls(body_height=height, feet=feet, foot_depth=depth, foot_height=0.02 * height,
                   foot_y=foot_y, overlay_y=-(max(half_y, foot_breadth) + 0.03 * height),
                   force_scale=float(force_scale), weight=w)

    @property
    def base_of_support(self):
        """(x_min, x_max) of the base of support: outer edge to outer edge of the feet, m."""
        return (min(f[0] for f in self.feet), max(f[1] for f in self.feet))

    @property
    def floor_half_width(self):
        """Half the floor's extent along x: one body height, m."""
        return self.body_height

    @property
    def com_radius(self):
        return 0.03 * self.body_height

    @property
    def cop_radius(self):
        return 0.02 * self.body_height

    @property
    def arrow_radius(self):
        return 0.008 * self.body_height

    @property
    def arrow_head_length(self):
        return 0.05 * self.body_height


def grf_rotation(grf):
    """Rotation (3, 3) taking the local +y axis to the floor reaction's direction.

    Parameters
    ----------
    grf : array_like, shape (2,)
        (horizontal x, vertical z) components, N. A force under 1e-9 N points up.
    """
    fx, fz = float(grf[0]), float(grf[1])
    n = np.hypot(fx, fz)
    dx, dz = (0.0, 1.0) if n < 1e-9 else (fx / n, fz / n)
    # columns: local x -> (dz, 0, -dx), local y -> (dx, 0, dz), local z -> (0, -1, 0)
    return np.array([[dz, dx, 0.0], [0.0, 0.0, -1.0], [-dx, dz, 0.0]])


def _pose(R=None, p=(0.0, 0.0, 0.0)):
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    T[:3, 3] = p
    return T


def overlay_poses(layout, com, grf, cop):
    """Homogeneous transforms (4, 4) and the arrow length of the overlays for one instant.

    Parameters
    ----------
    layout : SceneLayout
    com : array_like, shape (2,)
        Whole-body centre of mass (x, z), m.
    grf : array_like, shape (2,)
        Floor reaction on the body at O (x, z), N.
    cop : float
        Centre of pressure on the floor, x in m; NaN where it is undefined (no upward
        vertical reaction). When undefined or beyond the floor (abs(cop) > floor_half_width,
        as when the vertical reaction nears zero) the marker is hidden and the arrow is
        drawn at O: the floor force at O plus the ankle moment is the same load.

    Returns
    -------
    dict
        'com', 'cop', 'grf' (the arrow's frame at the CoP, local +y along the force),
        'grf_shaft' and 'grf_head' (in the arrow's frame) → (4, 4) arrays,
        'grf_length' → shaft length in m (the shaft is a unit-length cylinder scaled by
        (1, grf_length, 1)) and 'cop_visible' → bool.
    """
    com = np.asarray(com, float).reshape(-1)
    grf = np.asarray(grf, float).reshape(-1)
    if com.shape != (2,) or grf.shape != (2,):
        raise ShapeError(f"com and grf: expected shape (2,), found {com.shape} and {grf.shape}")
    y = layout.overlay_y
    cop = float(cop)
    cop_visible = bool(np.isfinite(cop) and abs(cop) <= layout.floor_half_width)
    if not cop_visible:
        cop = 0.0
    length = max(float(np.hypot(*grf)) * layout.force_scale, 1e-6)
    shaft = _pose(p=(0.0, 0.5 * length, 0.0))
    shaft[:3, :3] = np.diag([1.0, length, 1.0])
    return {
        "com": _pose(p=(com[0], y, com[1])),
        "cop": _pose(p=(cop, y, 0.0)),
        "grf": _pose(grf_rotation(grf), (cop, y, 0.0)),
        "grf_shaft": shaft,
        "grf_head": _pose(p=(0.0, length + 0.5 * layout.arrow_head_length, 0.0)),
        "grf_length": length,
        "cop_visible": cop_visible,
    }
