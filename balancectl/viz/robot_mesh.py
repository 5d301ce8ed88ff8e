"""The robot's visual meshes and where they are at a logged state, for the replay viewer.

The meshes are read from the ``<visual>`` elements of the *prepared* URDF (the text the run logged
as ``/model/urdf``; its mesh paths are absolute paths of the installed icub-models or
example-robot-data package, ``model/urdf.py``), loaded with trimesh. The link poses come from
Pinocchio's forward kinematics on a free-flyer model of the same URDF, at the logged base pose
(``state/base_position``, ``state/base_orientation``: the root link's frame, world) and joint
positions (``state/joint_positions``, in the log's joint order). No network, no ROS packages.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from balancectl.errors import ModelError
from balancectl.model.rotations import rpy_to_matrix

DEFAULT_RGBA = (0.70, 0.70, 0.72, 1.0)


@dataclass(frozen=True)
class VisualMesh:
    """One ``<visual>`` mesh: its triangles in the link frame (origin and scale applied)."""

    link: str
    vertices: np.ndarray  # (V, 3) [m] link frame, float32
    faces: np.ndarray  # (F, 3) uint32
    rgba: tuple[float, float, float, float]


def _floats(text: str | None, default: str) -> np.ndarray:
    return np.array([float(v) for v in (text or default).split()], dtype=np.float64)


def missing_meshes(urdf_text: str) -> list[str]:
    """Mesh files named by the URDF that do not exist on this machine."""
    root = ET.fromstring(urdf_text)
    return [
        fn for m in root.iter("mesh") if (fn := m.get("filename", "")) and not Path(fn).is_file()
    ]


def load_visual_meshes(urdf_text: str, cell: float = 0.0) -> tuple[list[VisualMesh], list[str]]:
    """Every mesh of every link's ``<visual>`` elements (boxes, cylinders and spheres made with
    trimesh's primitives), simplified to ``cell`` [m] (:func:`simplify`; 0: as they are), and a
    note per visual that could not be loaded."""
    import trimesh

    root = ET.fromstring(urdf_text)
    materials = {
        m.get("name"): m.find("color")
        for m in root.findall("material")
        if m.find("color") is not None
    }
    out: list[VisualMesh] = []
    notes: list[str] = []
    for link in root.findall("link"):
        name = link.get("name", "")
        for visual in link.findall("visual"):
            geometry = visual.find("geometry")
            if geometry is None or len(geometry) == 0:
                continue
            shape = geometry[0]
            try:
                if shape.tag == "mesh":
                    mesh = trimesh.load(shape.get("filename", ""), force="mesh")
                    mesh.apply_scale(_floats(shape.get("scale"), "1 1 1"))
                elif shape.tag == "box":
                    mesh = trimesh.creation.box(extents=_floats(shape.get("size"), "0 0 0"))
                elif shape.tag == "cylinder":
                    mesh = trimesh.creation.cylinder(
                        radius=float(shape.get("radius", 0)), height=float(shape.get("length", 0))
                    )
                elif shape.tag == "sphere":
                    mesh = trimesh.creation.icosphere(radius=float(shape.get("radius", 0)))
                else:
                    notes.append(f"link {name}: visual <{shape.tag}> not drawn")
                    continue
            except (OSError, ValueError) as exc:
                notes.append(f"link {name}: mesh {shape.get('filename')} not loaded ({exc})")
                continue
            origin = visual.find("origin")
            T = np.eye(4)
            if origin is not None:
                T[:3, :3] = rpy_to_matrix(_floats(origin.get("rpy"), "0 0 0"))
                T[:3, 3] = _floats(origin.get("xyz"), "0 0 0")
            mesh.apply_transform(T)
            vertices, faces = simplify(
                np.asarray(mesh.vertices),  # type: ignore[attr-defined]  # a Trimesh (force="mesh")
                np.asarray(mesh.faces),  # type: ignore[attr-defined]
                cell,
            )
            out.append(
                VisualMesh(
                    name,
                    np.asarray(vertices, dtype=np.float32),
                    np.asarray(faces, dtype=np.uint32),
                    _rgba(visual, materials),
                )
            )
    return out, notes


def simplify(vertices: np.ndarray, faces: np.ndarray, cell: float) -> tuple[np.ndarray, np.ndarray]:
    """Vertex clustering: every vertex snapped to the centroid of its ``cell`` [m] voxel,
    triangles that collapse dropped. The CAD meshes hold far more triangles than a browser drawing
    a whole humanoid in software needs (iCub: 273 k); 2 mm keeps the silhouettes."""
    if cell <= 0 or not len(faces):
        return vertices, faces
    keys = np.floor(vertices / cell).astype(np.int64)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    sums = np.zeros((len(first), 3))
    np.add.at(sums, inverse, vertices)
    counts = np.bincount(inverse, minlength=len(first))[:, None]
    new_vertices = (sums / counts).astype(np.float32)
    f = inverse[faces]
    keep = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])
    f = np.unique(np.sort(f[keep], axis=1), axis=0, return_index=True)[1]
    new_faces = inverse[faces][keep][np.sort(f)].astype(np.uint32)
    return new_vertices, new_faces


def _rgba(visual: ET.Element, materials: dict) -> tuple[float, float, float, float]:
    material = visual.find("material")
    if material is None:
        return DEFAULT_RGBA
    color = material.find("color")
    if color is None:
        color = materials.get(material.get("name"))
    if color is None:
        return DEFAULT_RGBA
    r, g, b, a = (list(_floats(color.get("rgba"), "0.7 0.7 0.72 1")) + [1.0])[:4]
    return (r, g, b, a)


class LinkKinematics:
    """World poses of the URDF's links from a base pose and joint positions (Pinocchio)."""

    def __init__(self, urdf_text: str, joint_names: list[str], links: list[str]) -> None:
        import pinocchio as pin

        self._pin = pin
        try:
            self.model = pin.buildModelFromXML(urdf_text, pin.JointModelFreeFlyer())
        except (RuntimeError, ValueError) as exc:
            raise ModelError(f"the logged URDF does not load in Pinocchio: {exc}") from exc
        self.data = self.model.createData()
        self._idx_q = []
        for j in joint_names:
            if not self.model.existJointName(j):
                raise ModelError(f"joint {j!r} of the log is not a joint of its URDF")
            self._idx_q.append(self.model.joints[self.model.getJointId(j)].idx_q)
        self._frames = {}
        for link in links:
            if self.model.existFrame(link, pin.FrameType.BODY):
                self._frames[link] = self.model.getFrameId(link, pin.FrameType.BODY)
        self.q = pin.neutral(self.model)

    def poses(
        self, p_base: np.ndarray, quat_xyzw: np.ndarray, q_j: np.ndarray
    ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """link -> (position (3,) [m], rotation matrix world <- link)."""
        pin = self._pin
        q = self.q
        q[:3] = p_base
        quat = np.asarray(quat_xyzw, dtype=np.float64)
        q[3:7] = quat / (np.linalg.norm(quat) or 1.0)
        q[self._idx_q] = q_j
        pin.forwardKinematics(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        out = {}
        for link, fid in self._frames.items():
            M = self.data.oMf[fid]
            out[link] = (M.translation.copy(), M.rotation.copy())
        return out
