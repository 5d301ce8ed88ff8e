"""benchmarks/compare_logs.py, the bit-for-bit check of issue 22: one ulp anywhere in a dataset
or an attribute is a difference; provenance, the wall clock and versions are not."""

from __future__ import annotations

import shutil

import h5py
import numpy as np

from benchmarks.compare_logs import compare, main


def _log(path):
    with h5py.File(path, "w") as f:
        f.attrs["controller"] = "momentum"
        f.attrs["created_utc"] = "2026-01-01T00:00:00Z"
        f.create_dataset("time", data=np.arange(5) * 1e-3)
        ds = f.create_dataset("com/position", data=np.linspace(0.0, 1.0, 15).reshape(5, 3))
        ds.attrs["units"] = "m"
        f.create_dataset("control/solve_time", data=np.full(5, 1e-4))
        f.create_group("provenance").attrs["platform"] = "a"
        f.create_group("metrics").attrs.update({"wall_time": 1.0, "fall_time": np.nan})


def test_one_ulp_differs_and_provenance_does_not(tmp_path, capsys):
    """An ulp in a dataset, a changed unit and a changed metric are reported; the creation
    time, /provenance, the wall-clock signal and the wall_time metric are left out."""
    old, new = tmp_path / "old.h5", tmp_path / "new.h5"
    _log(old)
    shutil.copy(old, new)
    with h5py.File(new, "a") as f:
        f.attrs["created_utc"] = "2027-01-01T00:00:00Z"
        f["control/solve_time"][0] = 5.0
        f["provenance"].attrs["platform"] = "b"
        f["metrics"].attrs["wall_time"] = 9.0
    assert compare(str(old), str(new)) == []
    assert main([str(old), str(new)]) == 0
    with h5py.File(new, "a") as f:
        x = f["com/position"]
        x[2, 1] = np.nextafter(x[2, 1], 2.0)
        x.attrs["units"] = "mm"
        f["metrics"].attrs["fall_time"] = 1.0
    diffs = compare(str(old), str(new))
    assert any("/com/position: values differ (first at row 2 of 5" in d for d in diffs)
    assert "/com/position attribute units: differs" in diffs
    assert "/metrics attribute fall_time: differs" in diffs
    assert main([str(old), str(new)]) == 1
    assert "3 differences" in capsys.readouterr().out


def test_a_table_with_a_text_field_compares_by_its_text(tmp_path):
    """/disturbances/pushes (a table whose link is a variable-length string): equal tables are
    equal whatever the address of their Python objects (compare once said "values differ" for
    two writes of the same pushes); a changed link is a difference."""
    dt = np.dtype([("link", h5py.string_dtype()), ("force", np.float64, (3,))])
    paths = []
    for name, link in (("a", "torso"), ("b", "torso"), ("c", "l_hand")):
        path = tmp_path / f"{name}.h5"
        table = np.zeros(2, dtype=dt)
        table["link"] = [link, "r_hand"]
        table["force"] = [[60.0, 0, 0], [0, -20.0, 0]]
        with h5py.File(path, "w") as f:
            f.create_dataset("disturbances/pushes", data=table)
        paths.append(path)
    assert compare(paths[0], paths[1]) == []
    assert compare(paths[0], paths[2]) == ["/disturbances/pushes: values differ"]
