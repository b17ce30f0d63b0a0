"""What balance-pin accepts as a body: a planar serial chain, physically valid.

:func:`check_chain` reads URDF XML (ours or a user's) and raises a one-line
:class:`URDFError` saying what it found unless the robot is

- fixed to the world (no ``floating`` or ``planar`` joint),
- a serial chain (no branch) of 1...6 revolute joints (``fixed`` joints are merged
  into their parent link by Pinocchio; ``continuous`` joints are read as revolute,
  since a balance model never turns a joint a full revolution and an unbounded
  joint would give Pinocchio a (cos, sin) coordinate, nq = 2 per joint),
- with every joint about one common horizontal axis (normal to gravity), none of zero
  length, every ``<origin>`` finite and within :data:`MAX_LENGTH`,
- upright at q = 0: the centre of mass each joint carries straight above it (no gravity
  torque, not a hanging chain), the equilibrium the linearization is taken about,
- without a ``<!DOCTYPE>`` (its entities would be expanded here and not by urdfdom),
- and every inertial physical: mass > 0, inertia symmetric positive definite, its
  principal moments satisfying the triangle inequality (each at most the sum of
  the other two); and every moving link with a mass. An all-zero inertial (mass
  0, inertia 0) is read as a massless frame, as Pinocchio does.
"""

from __future__ import annotations

import os
from contextlib import contextmanager
from functools import lru_cache

import numpy as np
import pinocchio as pin
from lxml import etree

from ..errors import BalancePinError

__all__ = ["URDFError", "URDFStructureError", "InertialError", "check_chain", "check_inertial",
           "MAX_JOINTS"]

#: Longest chain accepted.
MAX_JOINTS = 6

_REVOLUTE = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned")


class URDFError(BalancePinError):
    """A URDF that balance-pin cannot use as a body."""


class URDFStructureError(URDFError):
    """Not a planar serial chain of revolute joints fixed to the world."""


class InertialError(URDFError):
    """A link's inertial is not physically possible."""


def check_inertial(link, mass, inertia, rtol=1e-9, source=None):
    """Raise :class:`InertialError` unless (mass kg, 3x3 inertia kg·m²) is physical.

    ``source`` (a path) prefixes the message; ``rtol`` is the relative tolerance of
    the symmetry and triangle-inequality checks.
    """
    where = f"{source}: " if source else ""
    try:
        _check_inertial(link, mass, inertia, rtol)
    except InertialError as exc:
        raise InertialError(where + str(exc)) from None


def _check_inertial(link, mass, inertia, rtol):
    mass = float(mass)
    I = np.asarray(inertia, float)
    if not np.isfinite(mass) or mass <= 0:
        raise InertialError(f"link {link!r}: mass must be > 0 kg, got {mass:g}")
    if I.shape != (3, 3) or not np.all(np.isfinite(I)):
        raise InertialError(f"link {link!r}: inertia must be a finite 3x3 matrix, got {I.tolist()}")
    scale = max(np.abs(I).max(), 1e-300)
    if np.abs(I - I.T).max() > rtol * scale:
        raise InertialError(f"link {link!r}: inertia must be symmetric, got {I.tolist()} kg·m²")
    ev = np.linalg.eigvalsh(I)
    if ev.min() <= 0:
        raise InertialError(f"link {link!r}: inertia must be positive definite, "
                            f"principal moments {np.round(ev, 12).tolist()} kg·m²")
    if ev[0] + ev[1] < ev[2] * (1 - rtol):
        raise InertialError(f"link {link!r}: principal moments {np.round(ev, 12).tolist()} kg·m² "
                            f"break the triangle inequality ({ev[0]:.6g} + {ev[1]:.6g} < {ev[2]:.6g})")


def _parse(xml, source):
    """Strict lxml parse of ``xml`` (str): the ``<robot>`` root element."""
    # no entity expansion, no DTD or network access: what this parser reads is what urdfdom reads
    parser = etree.XMLParser(resolve_entities=False, load_dtd=False, no_network=True)
    try:
        root = etree.fromstring(xml.encode(), parser)
    except Exception as exc:  # lxml raises XMLSyntaxError, ValueError, ...
        raise URDFError(f"{source}: not a readable URDF ({type(exc).__name__}: "
                        f"{str(exc).splitlines()[0] if str(exc) else ''})") from None
    if root.getroottree().docinfo.doctype:
        # urdfdom (Pinocchio's reader) ignores a DTD, so an entity (&m; as a mass) would be a
        # different body for it than for this check: refuse instead of reading two bodies
        raise URDFError(f"{source}: a <!DOCTYPE> (entity declarations) is not accepted in a URDF; "
                        "write the values themselves")
    if root.tag != "robot":
        raise URDFError(f"{source}: not a readable URDF (root element <{root.tag}>, expected <robot>)")
    return root


def _named(el, kind, source):
    name = el.get("name")
    if not name:
        raise URDFError(f"{source}: not a readable URDF (a <{kind}> without a name)")
    return name


def _floats(el, attrs, what, source):
    """The float values of ``attrs`` of element ``el`` (all required)."""
    out = []
    for a in attrs:
        text = el.get(a)
        if text is None:
            raise InertialError(f"{source}: {what}: <{el.tag}> has no {a!r} attribute")
        try:
            out.append(float(text))
        except ValueError:
            raise URDFError(f"{source}: not a readable URDF ({what}: <{el.tag} {a}={text!r}> "
                            "is not a number)") from None
    return out


def _link_inertial(link, name, source):
    """(mass kg, inertia (3, 3) kg·m²) of ``<link>`` element ``link``, or None without ``<inertial>``.

    ``<mass value>`` and all six ``<inertia>`` attributes are required (as urdfdom, which
    Pinocchio uses, requires them; it would otherwise drop the whole inertial).
    """
    ine = link.find("inertial")
    if ine is None:
        return None
    what = f"link {name!r}"
    mass, inertia = ine.find("mass"), ine.find("inertia")
    if mass is None or inertia is None:
        raise InertialError(f"{source}: {what}: <inertial> without <{'mass' if mass is None else 'inertia'}>")
    (m,) = _floats(mass, ("value",), what, source)
    ixx, ixy, ixz, iyy, iyz, izz = _floats(inertia, ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"), what, source)
    return m, np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


#: Largest distance accepted in an ``<origin xyz>``, m (a 1e6 m link breaks the SVDs of the design).
MAX_LENGTH = 100.0


def _vector(el, attr, what, source, default="0 0 0"):
    """The 3 finite floats of attribute ``attr`` of ``el`` (``default`` when absent)."""
    text = el.get(attr, default)
    try:
        v = [float(t) for t in text.split()]
    except ValueError:
        v = []
    if len(v) != 3 or not all(np.isfinite(v)):
        raise URDFError(f"{source}: {what}: {attr}={text!r} must be three finite numbers")
    return np.array(v)


def _check_geometry(root, source):
    """Every ``<origin>`` three finite numbers within :data:`MAX_LENGTH`, every joint axis
    non-zero (urdfdom drops a NaN origin with its own 'Error:' lines; Pinocchio normalizes
    a zero axis into NaNs)."""
    for el in root.iter("joint", "inertial", "visual", "collision"):
        owner = el if el.tag == "joint" else el.getparent()
        what = f"{owner.tag} {owner.get('name')!r}" + ("" if el.tag == "joint" else f" <{el.tag}>")
        origin = el.find("origin")
        if origin is not None:
            xyz = _vector(origin, "xyz", what, source)
            _vector(origin, "rpy", what, source)
            if np.linalg.norm(xyz) > MAX_LENGTH:
                raise URDFError(f"{source}: {what}: origin xyz={origin.get('xyz')!r} is "
                                f"{np.linalg.norm(xyz):.3g} m away; at most {MAX_LENGTH:g} m is accepted")
        if el.tag == "joint" and el.get("type") != "fixed":
            axis = el.find("axis")
            if axis is not None and not np.linalg.norm(_vector(axis, "xyz", what, source, "1 0 0")) > 0:
                raise URDFStructureError(f"{source}: {what}: axis xyz={axis.get('xyz')!r} has zero length; "
                                         "give the direction the joint turns about")


def _check_structure(root, source):
    """Joint types, mimic, joint count and every link's inertial, from the ``<robot>`` element."""
    _check_geometry(root, source)
    joints = root.findall("joint")
    moving = []
    for j in joints:
        name, kind = _named(j, "joint", source), j.get("type")
        if kind in ("floating", "planar"):
            raise URDFStructureError(f"{source}: floating base: joint {name!r} is {kind!r}; "
                                     "the body must be fixed to the world")
        if kind == "prismatic":
            raise URDFStructureError(f"{source}: joint {name!r} is prismatic; only revolute "
                                     "(or continuous) joints are accepted")
        if kind not in ("revolute", "continuous", "fixed"):
            raise URDFStructureError(f"{source}: joint {name!r} has type {kind!r}; only revolute, "
                                     "continuous and fixed joints are accepted")
        mimic = j.find("mimic")
        if mimic is not None:
            raise URDFStructureError(f"{source}: joint {name!r} mimics {mimic.get('joint')!r}; "
                                     "mimic joints are not accepted")
        if kind != "fixed":
            moving.append(name)
    if not moving:
        raise URDFStructureError(f"{source}: no revolute joints (found "
                                 f"{len(joints)} fixed joints); nothing can move")
    if len(moving) > MAX_JOINTS:
        raise URDFStructureError(f"{source}: {len(moving)} revolute joints; at most {MAX_JOINTS} "
                                 "are accepted")
    for lk in root.findall("link"):
        name = _named(lk, "link", source)
        ine = _link_inertial(lk, name, source)
        # an all-zero inertial is a massless frame (an end-effector marker), not a body
        if ine is not None and not (ine[0] == 0 and not np.any(ine[1])):
            check_inertial(name, *ine, source=source)


def _as_revolute(root, xml):
    """Rewrite 'continuous' joints of ``root`` as 'revolute' with ±π limits (see the module
    docstring); return the XML text (``xml`` itself when there is none)."""
    changed = False
    for j in root.iter("joint"):
        if j.get("type") == "continuous":
            j.set("type", "revolute")
            lim = j.find("limit")
            if lim is None:
                lim = etree.SubElement(j, "limit", effort="10000", velocity="100")
            lim.set("lower", repr(-np.pi))
            lim.set("upper", repr(np.pi))
            changed = True
    return etree.tostring(root, encoding="unicode") if changed else xml


@lru_cache(maxsize=64)
def _checked_xml(xml, source):
    # the XML-level checks (strict parse, joint types, inertials) depend only on the text:
    # cached, so reloading a registered model does not parse it again (errors are not cached)
    root = _parse(xml, source)
    _check_structure(root, source)
    return _as_revolute(root, xml)


def check_chain(xml, source="URDF"):
    """Check ``xml`` is an acceptable body; return (``pinocchio.Model``, the XML used).

    Parameters
    ----------
    xml : str
        URDF XML.
    source : str
        How to name it in error messages (a path, or 'generated URDF').

    Returns
    -------
    model : pinocchio.Model
        nq = nv = n revolute joints, fixed base, gravity along -z.
    xml : str
        The XML Pinocchio read (continuous joints rewritten as revolute).

    Raises
    ------
    URDFStructureError, InertialError
        One line naming what was found.
    """
    xml = _checked_xml(xml, source)
    with _stderr_captured() as said:  # urdfdom prints its own 'Error:' lines on stderr
        try:
            model = pin.buildModelFromXML(xml)
        except Exception as exc:  # Pinocchio raises RuntimeError/ValueError with its own text
            model, failure = None, str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    if model is None:
        reason = _urdfdom_reason(said())
        raise URDFError(f"{source}: Pinocchio cannot read it ({failure}"
                        + (f"; urdfdom: {reason}" if reason else "") + ")") from None
    names = list(model.names)
    for i in range(1, model.njoints):
        kind = model.joints[i].shortname()
        if kind not in _REVOLUTE or model.joints[i].nq != 1:
            raise URDFStructureError(f"{source}: joint {names[i]!r} is a {kind}, expected a revolute joint")
        if model.parents[i] != i - 1:
            raise URDFStructureError(
                f"{source}: a branch: joint {names[i]!r} hangs from {names[model.parents[i]]!r}, "
                f"not from the previous joint {names[i - 1]!r}; only a serial chain is accepted")
        if model.inertias[i].mass <= 0:
            raise InertialError(f"{source}: the body moved by joint {names[i]!r} has no mass "
                                f"(mass {model.inertias[i].mass:g} kg)")
    data = model.createData()
    q0 = pin.neutral(model)
    J = pin.computeJointJacobians(model, data, q0)
    axes = np.reshape(J, (6, -1))[3:, :].T  # world-frame rotation axis of each joint at q = 0
    up = -model.gravity.linear / np.linalg.norm(model.gravity.linear)
    for i, a in enumerate(axes):
        if not np.allclose(a, axes[0], atol=1e-9):
            raise URDFStructureError(
                f"{source}: joints about different axes: {names[1]!r} about {np.round(axes[0], 9).tolist()}, "
                f"{names[i + 1]!r} about {np.round(a, 9).tolist()} (world frame, q = 0)")
    if abs(axes[0] @ up) > 1e-9:
        raise URDFStructureError(f"{source}: the joint axis {np.round(axes[0], 9).tolist()} is not "
                                 "horizontal (normal to gravity), so gravity cannot tip the chain")
    _check_upright(model, data, q0, up, names, source)
    return model, xml


#: Gravity torque at q = 0 accepted as "in equilibrium", as a fraction of m g |lever| of the body
#: a joint carries (a lean of about 1e-4 rad; example-robot-data's double pendulum leans 1.4e-5).
UPRIGHT_RTOL = 1e-4


def _check_upright(model, data, q0, up, names, source):
    """Refuse a chain that is not balanced upright at q = 0: the centre of mass of the links
    a joint carries must be straight above that joint (gravity torque ~ 0, and above rather
    than below: a hanging chain is an equilibrium too, but not a standing one)."""
    pin.forwardKinematics(model, data, q0)
    # data.com[i] (i > 0): the centre of mass of the subtree of joint i, in joint i's frame
    pin.centerOfMass(model, data, q0, True)
    g0 = np.linalg.norm(model.gravity.linear)
    tau = pin.computeGeneralizedGravity(model, data, q0)
    for i in range(1, model.njoints):
        lever = data.oMi[i].rotation @ data.com[i]  # joint → subtree centre of mass, world axes
        height = float(lever @ up)
        m = data.mass[i]
        if height < -1e-9:  # a centre of mass at the joint (neutral equilibrium) is accepted
            raise URDFStructureError(
                f"{source}: not upright at q = 0: the centre of mass carried by joint {names[i]!r} is "
                f"{-height:.3g} m below it (a hanging chain); balance-pin needs the body standing at q = 0")
        if abs(tau[i - 1]) > UPRIGHT_RTOL * m * g0 * np.linalg.norm(lever):
            side = abs(tau[i - 1]) / (m * g0)  # horizontal offset in the plane of motion
            raise URDFStructureError(
                f"{source}: not upright at q = 0: the centre of mass carried by joint {names[i]!r} is "
                f"{side:.3g} m beside the vertical through it (gravity torque {tau[i - 1]:.3g} N·m); "
                "balance-pin linearizes about q = 0, which must be the upright equilibrium")


@contextmanager
def _stderr_captured():
    """Send file descriptor 2 to a temporary file for the block (C++ libraries print there);
    yields a function returning what was written."""
    import sys
    import tempfile

    text = [""]
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError, AttributeError):  # no real stderr (embedded, captured)
        yield lambda: text[0]
        return
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield lambda: text[0]
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            text[0] = tmp.read().decode(errors="replace")


def _urdfdom_reason(text):
    """urdfdom's first 'Error:' message in ``text``, on one line ('' if none)."""
    for line in text.splitlines():
        if line.strip().startswith("Error:"):
            return line.strip()[len("Error:"):].strip()
    return ""

