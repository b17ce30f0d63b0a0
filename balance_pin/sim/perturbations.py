"""Perturbations of a simulation: external torque pulses and horizontal pushes.

Both are disturbances from outside the controller: they are added to the joint
torques after the actuator torque limits, so saturation never clips them.

Any planar chain of n joints: a pulse acts on an input, a joint or an absolute angle;
a push on any link (by name or 1-based index), at a distance from its joint checked
against the link's length (:func:`link_lengths`).

Angle convention: joint torques here are on Pinocchio's RELATIVE coordinates
q_1 = θ_1, q_i = θ_i − θ_{i−1} (N·m); see :mod:`balance_pin.dynamics.coordinates`.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..dynamics import coordinates as coords
from ..dynamics.forces import floor_axes
from ..errors import ParameterError, ShapeError, UnknownNameError, check_range

__all__ = ["TorquePulse", "Push", "Disturbances", "as_torque_pulse", "as_push",
           "TORQUE_CHANNELS", "LINKS", "link_names", "link_lengths", "link_index", "pulse_direction"]

#: Where a torque pulse can act on any chain (besides an input index 0..nu-1, a joint
#: name of the model, or 'theta<i>' for a generalized force on the absolute angle θ_i,
#: i = 1…n): 'input' the model's first input channel (the thesis's: a generalized force
#: on θ2), 'ankle' the base joint, 'hip' the joint named 'hip' (else the last one).
TORQUE_CHANNELS = ("input", "ankle", "hip", "theta1", "theta2")
#: Link aliases of every chain: 'legs' the lowest link (joint 1), 'upper' the top link
#: (joint n); besides, a link's URDF name or its 1-based index.
LINKS = {"legs": 1, "upper": -1}
_THETA = re.compile(r"^theta([1-9])$")


def link_names(model):
    """The URDF link moved by each joint, base first: tuple of n str."""
    pm = model.pin_model
    names = [None] * model.n_joints
    for f in pm.frames:
        if f.type == pin.FrameType.BODY and 1 <= f.parentJoint <= model.n_joints \
                and names[f.parentJoint - 1] is None:
            names[f.parentJoint - 1] = f.name
    return tuple(n or model.joint_names[i] for i, n in enumerate(names))


def _upright(model):
    pm = model.pin_model
    data = pm.createData()
    pin.forwardKinematics(pm, data, pin.neutral(pm))
    pin.updateFramePlacements(pm, data)
    return pm, data


def _visual_tops(model, pm, data, up):
    """{joint index: highest point (along up, m) of the visuals attached to it} at upright."""
    if not getattr(model, "urdf", None):
        return {}
    try:
        geom = pin.buildGeomFromUrdfString(pm, model.urdf, pin.GeometryType.VISUAL)
    except Exception:  # noqa: BLE001 - meshes that cannot be read: no visual extent
        return {}
    gdata = geom.createData()
    pin.updateGeometryPlacements(pm, data, geom, gdata)
    tops = {}
    for obj, M in zip(geom.geometryObjects, gdata.oMg):
        g = obj.geometry
        g.computeLocalAABB()
        lo, hi = np.asarray(g.aabb_local.min_), np.asarray(g.aabb_local.max_)
        corners = np.array([[a, b, c] for a in (lo[0], hi[0]) for b in (lo[1], hi[1]) for c in (lo[2], hi[2])])
        top = float(((corners @ M.rotation.T + M.translation) @ up).max())
        tops[obj.parentJoint] = max(tops.get(obj.parentJoint, -np.inf), top)
    return tops


def link_lengths(model):
    """Length of each link along the chain at upright, m, shape (n,).

    Link i < n: its joint to the next joint. The top link: the farthest of its
    visuals' top (URDF ``<visual>`` boxes, cylinders, ...), its fixed frames and
    twice its centre of mass, measured from its joint along the upward vertical.
    """
    pm, data = _upright(model)
    _, _, up = model.plane_axes
    n = model.n_joints
    z = [float(up @ data.oMi[j].translation) for j in range(1, n + 1)]
    out = [z[j + 1] - z[j] for j in range(n - 1)]
    top = 2.0 * float(up @ (data.oMi[n].act(pm.inertias[n].lever) - data.oMi[n].translation))
    for f, M in zip(pm.frames, data.oMf):
        if f.parentJoint == n:
            top = max(top, float(up @ M.translation) - z[-1])
    tops = _visual_tops(model, pm, data, up)
    if n in tops:
        top = max(top, tops[n] - z[-1])
    out.append(top)
    return np.array(out)


def link_index(model, link):
    """1-based joint index of ``link``: 'legs' (1), 'upper' (n), a URDF link name or an index 1…n."""
    n = model.n_joints
    if isinstance(link, (int, np.integer)) and not isinstance(link, bool):
        if not 1 <= link <= n:
            raise ParameterError(f"push link index must be in [1, {n}], got {link}")
        return int(link)
    names = link_names(model)
    if isinstance(link, str):
        if link.isdigit():
            return link_index(model, int(link))
        if link in names:
            return names.index(link) + 1
        if link in LINKS:
            return LINKS[link] % (n + 1) if LINKS[link] < 0 else LINKS[link]
    raise UnknownNameError(f"push link must be one of {', '.join(repr(k) for k in LINKS)}, a link of "
                           f"{model.name!r} ({', '.join(names)}) or an index 1…{n}, got {link!r}")


def pulse_direction(model, channel):
    """Joint-torque direction (relative coordinates, shape (n,)) of a 1 N·m pulse on ``channel``."""
    n, c = model.n_joints, channel
    if c == "input":
        c = 0
    if isinstance(c, str) and c.isdigit():
        c = int(c)
    if isinstance(c, (int, np.integer)) and not isinstance(c, bool):
        if not 0 <= c < model.nu:
            raise ParameterError(f"torque pulse input index must be in [0, {model.nu - 1}], got {c}")
        return model.S[:, int(c)].astype(float)
    names = tuple(model.joint_names)
    e = np.zeros(n)
    if isinstance(c, str):
        if c in names:
            e[names.index(c)] = 1.0
            return e
        if c == "ankle":
            e[0] = 1.0
            return e
        if c == "hip" and n >= 2:
            e[n - 1] = 1.0
            return e
        m = _THETA.match(c)
        if m and 1 <= int(m.group(1)) <= n:
            e[int(m.group(1)) - 1] = 1.0
            return coords.forces_absolute_to_relative(e)
    raise UnknownNameError(
        f"torque pulse channel must be an input index 0…{model.nu - 1}, 'input', 'ankle', 'hip', a joint of "
        f"{model.name!r} ({', '.join(names)}) or theta1…theta{n}, got {c!r}")


#: Shortest pulse or push accepted, s (one of duration 0 would never act).
MIN_DURATION = 1e-6


def _check_duration(field, value):
    """A pulse's or push's duration: a number in [MIN_DURATION, 1e6] s, 0 named as never acting."""
    d = check_range(field, value, 0.0, 1e6, unit="s")
    if d < MIN_DURATION:
        raise ParameterError(f"{field} must be at least {MIN_DURATION:g} s (a perturbation of duration "
                             f"{d:g} s never acts), got {d:g} s")
    return d


def _check_time(field, value):
    return check_range(field, value, 0.0, 1e6, unit="s")


@dataclass(frozen=True)
class TorquePulse:
    """A rectangular external torque: ``amplitude`` N·m on [start, start + duration) s.

    Parameters
    ----------
    amplitude : float
        N·m (sign included).
    start, duration : float
        s; the pulse is on for start <= t < start + duration.
    channel : str or int
        One of :data:`TORQUE_CHANNELS`, a joint name of the model ('knee', ...),
        'theta<i>' (a generalized force on θ_i), or an input index (the torque then
        enters as that input does, through the actuation matrix ``model.S``).
        Checked against the model by :meth:`direction`. Default 'input': the model's
        first input, which for the thesis actuation is the thesis's generalized
        force on θ2 (Annex A: amplitude 20 at t = 0.5 s).
    """

    amplitude: float
    start: float
    duration: float
    channel: object = "input"

    def __post_init__(self):
        check_range("torque pulse amplitude", self.amplitude, -1e5, 1e5, unit="N·m")
        _check_time("torque pulse start", self.start)
        _check_duration("torque pulse duration", self.duration)
        if not ((isinstance(self.channel, (int, np.integer)) and not isinstance(self.channel, bool))
                or isinstance(self.channel, str)):
            raise UnknownNameError(f"torque pulse channel must be an input index or a name, got {self.channel!r}")

    @property
    def end(self):
        """s."""
        return self.start + self.duration

    def direction(self, model):
        """Joint-torque direction (relative coordinates) of a 1 N·m pulse, shape (n,)."""
        return pulse_direction(model, self.channel)


@dataclass(frozen=True)
class Push:
    """A horizontal force ``force`` N on a link, on [start, start + duration) s.

    Parameters
    ----------
    force : float
        N along the floor's horizontal axis (+ in the direction a positive θ
        tips the body; see :func:`floor_axes`).
    start, duration : float
        s.
    height : float
        m, the point of application's distance from the link's joint along the
        link (at upright: its height above that joint), in [0, the link's length]
        (:func:`link_lengths`; checked by :class:`Disturbances` against the model).
    link : str or int
        'legs' (link 1, the base joint's), 'upper' (the top link, default), a URDF
        link name of the model ('thighs', ...) or a 1-based link index.
    """

    force: float
    start: float
    duration: float
    height: float
    link: str = "upper"

    def __post_init__(self):
        check_range("push force", self.force, -1e5, 1e5, unit="N")
        _check_time("push start", self.start)
        _check_duration("push duration", self.duration)
        check_range("push height", self.height, -10.0, 10.0, unit="m")
        if not (isinstance(self.link, str) or (isinstance(self.link, (int, np.integer))
                                               and not isinstance(self.link, bool))):
            raise UnknownNameError(f"push link must be a link name or index, got {self.link!r}")

    @property
    def end(self):
        """s."""
        return self.start + self.duration


def as_torque_pulse(p):
    """A :class:`TorquePulse` from itself or a tuple (amplitude, start, duration[, channel])."""
    if isinstance(p, TorquePulse):
        return p
    try:
        return TorquePulse(*p)
    except TypeError:
        raise ParameterError(f"a torque pulse is (amplitude N·m, start s, duration s[, channel]), got {p!r}") from None


def as_push(p):
    """A :class:`Push` from itself or a tuple (force, start, duration, height[, link])."""
    if isinstance(p, Push):
        return p
    try:
        return Push(*p)
    except TypeError:
        raise ParameterError(f"a push is (force N, start s, duration s, height m[, link]), got {p!r}") from None


class Disturbances:
    """The external joint torques and link forces of a list of pulses and pushes.

    Parameters
    ----------
    model : BalanceModel
    torque_pulses : sequence of TorquePulse or tuples
    pushes : sequence of Push or tuples
    """

    def __init__(self, model, torque_pulses=(), pushes=()):
        self.model = model
        self.pulses = tuple(as_torque_pulse(p) for p in torque_pulses)
        self.pushes = tuple(as_push(p) for p in pushes)
        self._pulse_dirs = [p.direction(model) for p in self.pulses]
        self._data = model.pin_model.createData()
        _, self._horizontal, up = floor_axes(model)
        self._joint = [link_index(model, p.link) for p in self.pushes]
        self._points = []
        if self.pushes:
            lengths = link_lengths(model)
            names = link_names(model)
            pm, data = _upright(model)
            for p, j in zip(self.pushes, self._joint):
                if not 0.0 <= p.height <= lengths[j - 1] + 1e-12:
                    raise ParameterError(
                        f"push height on link {names[j - 1]!r} must be in [0, {lengths[j - 1]:.4g}] m "
                        f"(from its joint {model.joint_names[j - 1]!r} to its end), got {p.height:g} m")
            # the point (m) in each joint's frame: height along the upward vertical at upright
            self._points = [data.oMi[j].rotation.T @ (p.height * up) for p, j in zip(self.pushes, self._joint)]

    def __bool__(self):
        return bool(self.pulses or self.pushes)

    def push_sites(self):
        """Where each push acts: tuple of (joint index j = 1…n of its link, point (3,) in
        joint j's frame, m), in the order of :attr:`pushes`."""
        return tuple((j, p.copy()) for j, p in zip(self._joint, self._points))

    @property
    def breakpoints(self):
        """Times (s) at which a pulse or push switches on or off."""
        ts = set()
        for p in self.pulses + self.pushes:
            if p.duration > 0:
                ts.update((p.start, p.end))
        return sorted(ts)

    def _active(self, p, t):
        return p.start <= t < p.end

    def _push_world_force(self, push):
        return push.force * self._horizontal

    def joint_torque(self, t, q, t_active=None):
        """Total external joint torque at time t (s), relative coordinates, shape (nv,) N·m.

        Pushes are mapped to joint torques by the transpose of the point's
        Jacobian (``pin.computeJointJacobian`` at configuration q, rad). Which
        perturbations are on is decided at ``t_active`` (default t): the simulator
        passes the middle of the current integration segment, so a step that ends
        exactly on a switch still sees the segment's value.
        """
        ta = t if t_active is None else t_active
        tau = np.zeros(self.model.pin_model.nv)
        for p, d in zip(self.pulses, self._pulse_dirs):
            if self._active(p, ta):
                tau += p.amplitude * d
        for k, p in enumerate(self.pushes):
            if self._active(p, ta):
                tau += self.point_jacobian(q, k).T @ self._push_world_force(p)
        return tau

    def point_jacobian(self, q, push):
        """Linear Jacobian (world frame) of a push's point, shape (3, nv), m/rad.

        ``push`` is the index of one of :attr:`pushes` (or the Push itself).
        """
        k = self.pushes.index(push) if isinstance(push, Push) else int(push)
        pm, d = self.model.pin_model, self._data
        jid = self._joint[k]
        q = np.asarray(q, float)
        pin.forwardKinematics(pm, d, q)  # computeJointJacobian does not update data.oMi
        J_local = pin.computeJointJacobian(pm, d, q, jid)
        point = pin.SE3(np.eye(3), self._points[k])
        J_point = point.toActionMatrixInverse() @ J_local  # 6D Jacobian of the point frame, local axes
        return d.oMi[jid].rotation @ J_point[:3]

    def link_forces(self, t, q):
        """External spatial forces for ``pin.rnea(..., fext)``: list (njoints) of pin.Force, local frames.

        Each push's world force F at point p of its link becomes (Rᵀ F, p × Rᵀ F)
        in its joint's frame.
        """
        pm, d = self.model.pin_model, self._data
        fext = [pin.Force.Zero() for _ in range(pm.njoints)]
        active = [k for k, p in enumerate(self.pushes) if self._active(p, t)]
        if not active:
            return fext
        pin.forwardKinematics(pm, d, np.asarray(q, float))
        for k in active:
            p, jid = self.pushes[k], self._joint[k]
            f_local = d.oMi[jid].rotation.T @ self._push_world_force(p)
            point = self._points[k]
            fext[jid] = fext[jid] + pin.Force(f_local, np.cross(point, f_local))
        return fext

    def describe(self):
        """Plain-data description (for results and JSON)."""
        return {
            "torque_pulses": [{"amplitude_Nm": p.amplitude, "start_s": p.start, "duration_s": p.duration,
                               "channel": p.channel} for p in self.pulses],
            "pushes": [{"force_N": p.force, "start_s": p.start, "duration_s": p.duration,
                        "height_m": p.height, "link": p.link} for p in self.pushes],
        }


def _finite(x):
    return all(math.isfinite(v) for v in np.ravel(x))


def check_vector(field, value, n, low=-np.inf, high=np.inf, unit=""):
    """Array of shape (n,) of finite floats in [low, high] (scalars broadcast), else ParameterError/ShapeError."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"{field} must be numbers, got {value!r}") from None
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise ShapeError(f"{field}: expected shape ({n},), found {arr.shape}")
    if not _finite(arr) or np.any(arr < low) or np.any(arr > high):
        u = f" {unit}" if unit else ""
        raise ParameterError(f"{field} must be finite, in [{low}, {high}]{u}, got {arr.tolist()}")
    return arr
