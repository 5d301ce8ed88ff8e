"""The replay's meshes: vertex clustering keeps the shape and drops only collapsed triangles; the
visuals of the prepared iCub URDF all load, with their materials' colours."""

from __future__ import annotations

import numpy as np
import trimesh

from balancectl.viz.robot_mesh import load_visual_meshes, simplify


def test_simplify_moves_no_vertex_further_than_a_cell():
    """A finely tessellated sphere (r = 5 cm) clustered to 4 mm: fewer triangles, none
    degenerate, every new vertex within one cell diagonal of the old surface, the bounding box
    kept to a cell."""
    mesh = trimesh.creation.icosphere(subdivisions=5, radius=0.05)
    v, f = simplify(np.asarray(mesh.vertices), np.asarray(mesh.faces), 0.004)
    assert len(f) < 0.5 * len(mesh.faces)
    assert np.all((f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2]))
    assert f.max() < len(v)
    r = np.linalg.norm(v, axis=1)
    assert np.all(np.abs(r - 0.05) < np.sqrt(3) * 0.004)
    np.testing.assert_allclose(v.max(axis=0), mesh.vertices.max(axis=0), atol=0.004)
    same_v, same_f = simplify(np.asarray(mesh.vertices), np.asarray(mesh.faces), 0.0)
    assert len(same_f) == len(mesh.faces)


def test_icub_visuals_load_with_colours(icub):
    """Every <visual> of the prepared iCub URDF loads (no note), in the URDF's colours."""
    meshes, notes = load_visual_meshes(icub.urdf.text, cell=0.004)
    assert notes == []
    assert len(meshes) == icub.urdf.text.count("<visual>")
    assert {m.link for m in meshes} >= {"root_link", "chest", "l_foot", "r_foot"}
    assert (0.635, 0.137, 0.114, 1.0) in {m.rgba for m in meshes}  # iCub's red, r_hip_3_color
