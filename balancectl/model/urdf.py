"""One prepared URDF, generated from the packaged one, loaded by *both* engines.

PyBullet and Pinocchio must see the same rigid-body tree, so the packaged URDF is rewritten once:

* every movable joint that the robot's YAML does not list as controlled becomes ``fixed``, at its
  locked angle (the angle is folded into the joint origin);
* links with no ``<inertial>`` that hang off fixed joints and carry nothing are removed: PyBullet
  gives each of them 1 kg and unit inertia (the raw iCub URDF loads as 207 kg instead of 33.06 kg),
  while Pinocchio gives them zero mass;
* ``package://`` mesh paths become absolute paths of the installed package (PyBullet does not
  resolve them for a URDF written elsewhere);
* ``<gazebo>`` and ``<sensor>`` elements, which neither engine uses, are dropped.

We do *not* use PyBullet's ``URDF_MERGE_FIXED_LINKS``: it was measured to shift the CoM by 2 cm and
the joint mass matrix by 37%.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.metadata
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from balancectl.errors import ModelError, UnknownNameError
from balancectl.model.config import RobotConfig
from balancectl.model.rotations import matrix_to_rpy, rotation_about_axis, rpy_to_matrix


@dataclass(frozen=True)
class PreparedUrdf:
    """The URDF both engines load, and where it came from."""

    path: Path  # the prepared file
    text: str  # its exact text (logged as /model/urdf)
    source: Path  # the packaged URDF it was made from
    removed_links: tuple[str, ...]
    locked_joints: tuple[str, ...]


def packaged_urdf(config: RobotConfig) -> Path:
    """Path of the URDF shipped by the installed package named in the robot's YAML (``urdf:``
    ``package`` + ``model``, or ``distribution`` + ``file``)."""
    src = config.urdf
    if src.distribution is not None:
        path = _distribution_file(config.name, src.distribution, str(src.file))
    else:
        path = _get_model_file(config.name, str(src.package), str(src.model))
    if not path.exists():
        raise ModelError(f"robot {config.name}: URDF {path} does not exist")
    return path


def _get_model_file(robot: str, package: str, model: str) -> Path:
    try:
        module = importlib.import_module(package)
    except ImportError as exc:
        raise ModelError(
            f"robot {robot}: the package {package!r} that ships its URDF is not "
            f"installed (pip install {package.replace('_', '-')})"
        ) from exc
    try:
        return Path(module.get_model_file(model))
    except Exception as exc:  # the package's own error for an unknown model
        names: list[str] = getattr(module, "get_robot_names", lambda: [])()
        raise UnknownNameError("model", model, names, where=package) from exc


def _distribution_file(robot: str, distribution: str, file: str) -> Path:
    """A file of an installed distribution, found through its RECORD (no import needed)."""
    try:
        dist = importlib.metadata.distribution(distribution)
    except importlib.metadata.PackageNotFoundError as exc:
        raise ModelError(
            f"robot {robot}: urdf.distribution: {distribution!r} (which ships its URDF) is not "
            f"installed (pip install {distribution})"
        ) from exc
    listed = {str(f) for f in dist.files or ()}
    if file not in listed:
        urdfs = sorted(f for f in listed if f.endswith(".urdf"))
        raise UnknownNameError("file", file, urdfs, where=f"distribution {distribution}")
    return Path(str(dist.locate_file(file))).resolve()


def _resolve_package_uri(uri: str, urdf_path: Path) -> str:
    """``package://NAME/rest`` -> absolute path: NAME is a folder above the URDF's folder."""
    rest = uri[len("package://") :]
    pkg, _, tail = rest.partition("/")
    for parent in urdf_path.parents:
        if parent.name == pkg:
            return str(parent / tail)
        if (parent / pkg).is_dir():
            return str(parent / pkg / tail)
    raise ModelError(f"{urdf_path}: cannot resolve {uri}: no folder {pkg!r} above the URDF")


def _fold_lock_angle(joint: ET.Element, angle: float) -> None:
    """Make a revolute joint fixed at ``angle`` [rad] by folding the rotation into its origin."""
    origin = joint.find("origin")
    if origin is None:
        origin = ET.SubElement(joint, "origin", {"xyz": "0 0 0", "rpy": "0 0 0"})
    if angle != 0.0:
        axis_el = joint.find("axis")
        axis = (
            np.array([float(v) for v in (axis_el.get("xyz", "1 0 0").split())])
            if axis_el is not None
            else np.array([1.0, 0, 0])
        )
        if joint.get("type") == "prismatic":
            xyz = np.array([float(v) for v in origin.get("xyz", "0 0 0").split()])
            R0 = rpy_to_matrix([float(v) for v in origin.get("rpy", "0 0 0").split()])
            xyz = xyz + R0 @ (angle * axis / np.linalg.norm(axis))
            origin.set("xyz", " ".join(repr(float(v)) for v in xyz))
        else:
            R0 = rpy_to_matrix([float(v) for v in origin.get("rpy", "0 0 0").split()])
            R = R0 @ rotation_about_axis(axis, angle)
            origin.set("rpy", " ".join(repr(float(v)) for v in matrix_to_rpy(R)))
    joint.set("type", "fixed")
    for tag in ("axis", "limit", "dynamics", "safety_controller", "calibration", "mimic"):
        for el in joint.findall(tag):
            joint.remove(el)


def prepare_urdf_text(config: RobotConfig, source: Path) -> tuple[str, list[str], list[str]]:
    """The prepared URDF text, the removed links and the joints that were locked."""
    try:
        root = ET.parse(source).getroot()
    except ET.ParseError as exc:
        raise ModelError(f"{source}: not a readable URDF: {exc}") from exc
    for tag in ("gazebo", "sensor", "transmission"):
        for el in root.findall(tag):
            root.remove(el)

    joints = {_attr(j, "name"): j for j in root.findall("joint")}
    movable = {n for n, j in joints.items() if j.get("type") not in ("fixed", "floating", "planar")}
    unknown = [j for j in config.joints if j not in movable]
    if unknown:
        raise UnknownNameError("joint", unknown[0], sorted(movable), where=f"robot {config.name}")
    locked_angles = config.locked_radians()
    bad_locked = [j for j in locked_angles if j not in movable or j in config.joints]
    if bad_locked:
        raise ModelError(
            f"robot {config.name}: locked_joints {bad_locked} are not movable joints outside 'joints'"
        )
    locked = sorted(movable - set(config.joints))
    for name in locked:
        _fold_lock_angle(joints[name], locked_angles.get(name, 0.0))

    # Remove inertia-less leaves on fixed joints until none is left.
    removed: list[str] = []
    links = {_attr(link, "name"): link for link in root.findall("link")}
    while True:
        parents = {_attr(_child(j, "parent"), "link") for j in root.findall("joint")}
        child_joint = {_attr(_child(j, "child"), "link"): j for j in root.findall("joint")}
        victims = [
            n
            for n, link in links.items()
            if link.find("inertial") is None
            and n not in parents
            and n in child_joint
            and child_joint[n].get("type") == "fixed"
        ]
        if not victims:
            break
        for n in victims:
            root.remove(links.pop(n))
            root.remove(child_joint[n])
            removed.append(n)

    for foot in config.feet.values():
        if foot.link not in links:
            raise UnknownNameError("link", foot.link, links, where=f"robot {config.name} feet")
        if links[foot.link].find("inertial") is None:
            raise ModelError(f"robot {config.name}: foot link {foot.link} has no <inertial>")

    for mesh in root.iter("mesh"):
        fn = mesh.get("filename", "")
        if fn.startswith("package://"):
            mesh.set("filename", _resolve_package_uri(fn, source))
        elif fn and not os.path.isabs(fn):
            mesh.set("filename", str((source.parent / fn).resolve()))

    ET.indent(root)
    text = '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n"
    return text, removed, locked


def urdf_joint_dynamics(text: str, joints: list[str] | tuple[str, ...], key: str) -> np.ndarray:
    """Each joint's ``<dynamics key="...">`` of a URDF text (``damping`` [N m s/rad] or
    ``friction`` [N m]), in the order of ``joints``; 0 where a joint has none (URDF's default)."""
    root = ET.fromstring(text)
    by_name = {j.get("name"): j for j in root.findall("joint")}
    out = np.zeros(len(joints))
    for i, name in enumerate(joints):
        joint = by_name.get(name)
        if joint is None:
            raise UnknownNameError("joint", name, sorted(n for n in by_name if n), where="URDF")
        dyn = joint.find("dynamics")
        value = dyn.get(key) if dyn is not None else None
        if value is not None:
            try:
                out[i] = float(value)
            except ValueError:
                raise ModelError(f"URDF joint {name}: <dynamics {key}={value!r}>") from None
    return out


def _attr(el: ET.Element, key: str) -> str:
    """An attribute the URDF must have (a clear error, not a None, when it is missing)."""
    value = el.get(key)
    if value is None:
        raise ModelError(f"URDF: <{el.tag}> without its '{key}' attribute")
    return value


def _child(el: ET.Element, tag: str) -> ET.Element:
    found = el.find(tag)
    if found is None:
        raise ModelError(f"URDF: <{el.tag} name={el.get('name')!r}> without its <{tag}>")
    return found


def _cache_dir() -> Path:
    base = os.environ.get("BALANCECTL_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"),
        "balancectl",
    )
    path = Path(base) / "urdf"
    path.mkdir(parents=True, exist_ok=True)
    return path


def prepare_urdf(config: RobotConfig) -> PreparedUrdf:
    """Write the prepared URDF (content-addressed, so concurrent runs share it safely)."""
    source = packaged_urdf(config)
    text, removed, locked = prepare_urdf_text(config, source)
    digest = hashlib.sha256(text.encode()).hexdigest()[:16]
    path = _cache_dir() / f"{config.name}-{digest}.urdf"
    if not path.exists() or path.read_text() != text:
        tmp = path.with_suffix(f".tmp{os.getpid()}")
        tmp.write_text(text)
        os.replace(tmp, path)
    return PreparedUrdf(path, text, source, tuple(removed), tuple(locked))
