"""PyBulletPlant's plant I/O through Bullet's client C API (sim/bullet_capi.py, _bullet_capi.c)
against pybullet's own functions (the Python path): the same bits in states, contacts and whole
runs, the C path taken on this machine's pybullet, and the fallback when it cannot be verified."""

from __future__ import annotations

import math
import shutil
import subprocess

import numpy as np
import pybullet
import pytest

from balancectl.log import RunLog, dataset_digest
from balancectl.model.sampling import random_state
from balancectl.paths import scenarios_dir
from balancectl.runner import Simulation, run
from balancectl.scenario import load_scenario
from balancectl.sim import bullet_capi
from balancectl.sim.plant import PlantOptions
from balancectl.sim.pybullet_plant import PyBulletPlant

FIELDS = ("p_base", "quat_world_base", "R_world_base", "v_base", "omega_base", "q_j", "dq_j")
SIDES = ("left", "right")


@pytest.fixture
def pair(icub):
    """(C API plant, Python-path plant) of one robot, closed afterwards."""
    a, b = PyBulletPlant(icub, PlantOptions()), PyBulletPlant(icub, PlantOptions(), capi=False)
    yield a, b
    a.close()
    b.close()


def _same(x: np.ndarray, y: np.ndarray) -> bool:
    """Bit for bit (NaN where NaN, -0.0 where -0.0)."""
    x, y = np.asarray(x), np.asarray(y)
    return x.shape == y.shape and x.dtype == y.dtype and x.tobytes() == y.tobytes()


def _assert_same_state(a, b) -> None:
    for name in FIELDS:
        assert _same(getattr(a, name), getattr(b, name)), name


def _assert_same_contacts(a: PyBulletPlant, b: PyBulletPlant) -> list[int]:
    """Both plants' contacts now are the same, bit for bit; the points per foot."""
    assert a.ground_contact_links() == b.ground_contact_links()
    counts = []
    for side in SIDES:
        fa, fb = a.foot_contact(side), b.foot_contact(side)
        assert _same(fa.wrench, fb.wrench), side
        assert _same(fa.cop, fb.cop), side
        assert (fa.in_contact, fa.n_points) == (fb.in_contact, fb.n_points), side
        assert _same(fa.p_sole, fb.p_sole) and _same(fa.R_sole, fb.R_sole), side
        counts.append(fa.n_points)
    return counts


def test_the_c_api_is_used_on_this_pybullet(icub):
    """This machine's pybullet is the build the C path supports: a plant that silently took the
    Python path would fail here."""
    assert pybullet.getAPIVersion() == bullet_capi.API_VERSION
    assert bullet_capi._bullet_capi is not None
    assert bullet_capi.clients_array(pybullet) != 0
    with PyBulletPlant(icub) as w:
        assert w.kernel_name == "c-api"
        w.reset(icub.standing_state())
        w.refresh_contacts()  # both feet down: the first contact set verified, still on
        assert w.kernel_name == "c-api" and w._io.contacts_verified
    with PyBulletPlant(icub, capi=False) as w:
        assert w.kernel_name == "c"
    with PyBulletPlant(icub, kernel=False) as w:
        assert w.kernel_name == "python"


def test_the_env_var_forces_the_python_path(icub, monkeypatch):
    monkeypatch.setenv(bullet_capi.ENV, "python")
    with PyBulletPlant(icub) as w:
        assert w.kernel_name == "c" and w._io is None


def test_states_at_random_configurations_are_the_python_paths(pair, icub, rng):
    """reset to random states (balancectl/model/sampling.py), then after steps with random
    torques: every field of read_state bit for bit."""
    a, b = pair
    for _ in range(10):
        s = random_state(icub, rng, velocity=2.0)
        for w in pair:
            w.reset(s)
        _assert_same_state(a.read_state(), b.read_state())
        for _ in range(5):
            tau = rng.normal(size=icub.n) * 2.0
            for w in pair:
                w.apply_torques(tau)
                w.step()
            _assert_same_state(a.read_state(), b.read_state())


def test_a_non_finite_state_takes_numpys_rules(pair, icub):
    """A NaN in Bullet's state: the C path declines and converts the raw values as the Python path
    does (NaN where numpy puts NaN)."""
    a, b = pair
    s = icub.standing_state()
    s.dq_j = s.dq_j.copy()
    s.dq_j[3] = math.nan
    s.v_base = np.array([math.nan, 0.0, 0.0])
    for w in pair:
        w.reset(s)
    sa, sb = a.read_state(), b.read_state()
    assert math.isnan(sa.v_base[0]) and math.isnan(sa.dq_j[3])
    _assert_same_state(sa, sb)


def _compare_steps(pair, icub, s0, steps: int) -> list[list[int]]:
    """Both plants from ``s0``, zero torques: contacts and states bit for bit at every step; the
    points per foot at each step."""
    a, b = pair
    for w in pair:
        w.reset(s0)
        w.refresh_contacts()
    counts = []
    for _ in range(steps):
        counts.append(_assert_same_contacts(a, b))
        _assert_same_state(a.read_state(), b.read_state())
        for w in pair:
            w.apply_torques(np.zeros(icub.n))
            w.step()
    return counts


def test_contacts_with_both_feet_down(pair, icub):
    """Standing: Bullet's manifold grows to three or more points per flat sole within a few steps."""
    counts = _compare_steps(pair, icub, icub.standing_state(), 20)
    assert min(counts[-1]) >= 3, counts


def test_contacts_on_the_toe_edges(pair, icub):
    """foot_roll_toes.yaml's start: both soles pitched 3 deg, heels up: Bullet's manifold grows to
    the two points of each toe edge."""
    from balancectl.sim.initial import initial_state

    sc = load_scenario(scenarios_dir() / "foot_roll_toes.yaml").scenario
    counts = _compare_steps(pair, icub, initial_state(icub, sc), 20)
    assert counts[-1] == [2, 2], counts
    for side in SIDES:  # the centre of pressure on the toe edge, 0.08 m ahead of the sole origin
        assert pair[0].foot_contact(side).cop[0] == pytest.approx(0.08, abs=0.01)


def _digests(path) -> dict[str, str]:
    d = dataset_digest(path)
    return {k: v for k, v in d.items() if not k.endswith("solve_time")}


@pytest.mark.parametrize(
    ("scenario", "sets"),
    [
        ("nava_two_feet.yaml", ["duration=0.3"]),
        ("nava_one_foot.yaml", ["duration=0.3"]),  # the stance foot welded
        ("push_forward.yaml", ["duration=0.4", "pushes.0.t_start=0.1"]),
        ("ramv_stand.yaml", ["duration=0.3"]),  # the PD joint servo (torques)
        ("ramv_stand.yaml", ["duration=0.3", "controller.servo.type=rigid_engine"]),
        ("foot_roll_toes.yaml", ["duration=0.3"]),  # toe edges on the ground
    ],
)
def test_whole_runs_are_the_python_paths_bit_for_bit(tmp_path, monkeypatch, scenario, sets):
    """The same scenario through the C API and through pybullet's functions: every dataset but
    the wall-clock solve times has the same bytes; the logs say which path ran."""
    loaded = load_scenario(scenarios_dir() / scenario, sets)
    fast = run(loaded, tmp_path / "capi")
    monkeypatch.setenv(bullet_capi.ENV, "python")
    slow = run(loaded, tmp_path / "python")
    assert fast.status == slow.status and fast.t_end == slow.t_end
    da, db = _digests(fast.path), _digests(slow.path)
    assert "state/joint_positions" in da and "contacts/left/wrench" in da
    assert da == db
    with RunLog(fast.path) as la, RunLog(slow.path) as lb:
        assert "state=c-api" in la.attrs["kernel_path"]
        assert "state=c " in lb.attrs["kernel_path"] + " "
        assert len(la.time) > 10


def test_the_simulation_reports_the_c_api(icub):
    sim = Simulation(load_scenario(scenarios_dir() / "nava_two_feet.yaml", ["duration=0.01"]))
    try:
        assert sim.kernel_path().endswith("state=c-api")
    finally:
        sim.close()


# -- the guards -------------------------------------------------------------------------------
def test_another_api_version_falls_back_without_error(icub, monkeypatch):
    monkeypatch.setattr(pybullet, "getAPIVersion", lambda: bullet_capi.API_VERSION + 1)
    with PyBulletPlant(icub) as w:
        assert w.kernel_name == "c"
        w.reset(icub.standing_state())
        w.refresh_contacts()
        assert w.foot_contact("left").in_contact


def test_contacts_that_differ_from_pybullets_turn_the_c_api_off(icub, monkeypatch):
    monkeypatch.setattr(bullet_capi.CapiIO, "_same_points", lambda self, n, points: False)
    with PyBulletPlant(icub) as w:
        assert w.kernel_name == "c-api"  # (no contact yet: robot in the air)
        w.reset(icub.standing_state())
        w.refresh_contacts()
        assert w.kernel_name == "c"
        pts = pybullet.getContactPoints(bodyA=w.body, bodyB=w.plane, physicsClientId=w._cid)
        on_left = [c for c in pts if c[3] == w.foot_link["left"]]
        assert w.foot_contact("left").n_points == len(on_left) >= 1  # the Python path's answer


def test_wrong_symbol_offsets_do_not_bind(icub):
    """bind() checks the load base against dladdr on two exported symbols: offsets that are not
    this file's are refused, and an earlier successful bind stays in force."""
    import os

    from balancectl.sim import _bullet_capi

    path = os.path.realpath(pybullet.__file__)
    st = os.stat(path)
    good = bullet_capi._symbols(path, st.st_mtime_ns, st.st_size)
    assert good is not None
    assert _bullet_capi.bind(path, good[0] + 16, good[1], good[2]) == 0
    assert _bullet_capi.bind(path, good[0], good[1] + 16, good[2]) == 0
    assert _bullet_capi.bind("/nonexistent/pybullet.so", *good) == 0
    with PyBulletPlant(icub) as w:  # the cached, good binding still works
        assert w.kernel_name == "c-api"
        s = w.read_state()
        w._io = None  # the same plant through pybullet's functions
        _assert_same_state(s, w.read_state())


def test_the_symbol_table_reader_against_nm(tmp_path):
    """_elf_symbols' values and sizes are nm's (an independent ELF reader); a file without a
    symbol table or not ELF at all gives nothing."""
    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("no nm on this machine")
    path = pybullet.__file__
    names = (*bullet_capi.EXPORTED, bullet_capi.CLIENTS, "sNumPhysicsClients")
    ours = bullet_capi._elf_symbols(path, names)
    out = subprocess.run([nm, "-S", path], capture_output=True, text=True, check=True).stdout
    theirs = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 4 and parts[3] in names:
            theirs[parts[3]] = (int(parts[0], 16), int(parts[1], 16))
    assert ours == theirs and len(ours) == len(names)
    assert ours[bullet_capi.CLIENTS][1] == bullet_capi.CLIENTS_SIZE
    not_elf = tmp_path / "x.so"
    not_elf.write_bytes(b"not an ELF file" * 10)
    assert bullet_capi._elf_symbols(str(not_elf), names) == {}
    strip = shutil.which("strip")
    if strip is not None:  # a stripped shared object: no .symtab, so no C path
        from balancectl.sim import _bullet_capi

        stripped = tmp_path / "stripped.so"
        shutil.copy(_bullet_capi.__file__, stripped)
        subprocess.run([strip, str(stripped)], check=True)
        assert bullet_capi._elf_symbols(str(stripped), ("PyInit__bullet_capi",)) == {}
        assert "PyInit__bullet_capi" in bullet_capi._elf_symbols(
            _bullet_capi.__file__, ("PyInit__bullet_capi",)
        )


def test_without_a_ground_plane(icub, rng):
    """PlantOptions(ground=False): no contact query at all, no contacts, the same free fall."""
    opts = PlantOptions(ground=False)
    with PyBulletPlant(icub, opts) as a, PyBulletPlant(icub, opts, capi=False) as b:
        assert a.kernel_name == "c-api"
        for w in (a, b):
            w.reset(icub.standing_state())
            w.refresh_contacts()
        for _ in range(5):
            assert a.ground_contact_links() == b.ground_contact_links() == set()
            assert _assert_same_contacts(a, b) == [0, 0]
            tau = rng.normal(size=icub.n)
            for w in (a, b):
                w.apply_torques(tau)
                w.step()
            _assert_same_state(a.read_state(), b.read_state())


def test_a_connection_closed_behind_the_plants_back_raises(icub):
    """The C calls read the connection's handle from pybullet's client table at each call, as
    pybullet's own functions do: after a disconnect by anyone (here pybullet.disconnect on the
    plant's client id, not the plant's close), every call raises RuntimeError instead of reaching
    a freed client."""
    w = PyBulletPlant(icub)
    try:
        assert w.kernel_name == "c-api"
        io = w._io
        w.read_state()
        pybullet.disconnect(physicsClientId=w._cid)
        out = np.empty(25 + 2 * icub.n)
        with pytest.raises(RuntimeError, match="not connected"):
            io.read_state(w._R_B_inertial, w._p_B_inertial, out)
        with pytest.raises(RuntimeError, match="not connected"):
            io.step()
        with pytest.raises(RuntimeError, match="not connected"):
            io.apply_torques(np.zeros(icub.n))
        with pytest.raises(RuntimeError, match="not connected"):
            io.ground_points()
    finally:
        w._io = None  # the connection is gone: close() has nothing left to disconnect
        try:
            w.close()
        except Exception:
            pass
