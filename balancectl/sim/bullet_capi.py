"""PyBulletPlant's per-tick plant I/O through Bullet's client C API (balancectl/sim/_bullet_capi.c).

pybullet's functions are wrappers over the ``b3*`` functions of Bullet's client C API, which the
pybullet extension exports. Per physics step the runner reads the state, asks for the ground
contacts, writes the torques and steps: through pybullet, five calls that build ~150 Python
objects (getBasePositionAndOrientation, getBaseVelocity and getJointStates make three
actual-state requests for one state). :class:`CapiIO` makes the same requests to the same server
from C, on the plant's own pybullet connection, into preallocated buffers. The data are the
same, bit for bit, as those of pybullet's functions with the state converted by _state_kernel.c
(``kernel_name`` ``c``, the default before): tests/test_bullet_capi.py compares states, contacts
and whole runs. (The pure Python conversion, ``kernel=False``, agrees with both to rounding:
tests/test_state_kernel.py.)

The connection's handle is private to pybullet: ``sPhysicsClients1``, pybullet.c's static array
of ``b3PhysicsClientHandle`` indexed by ``physicsClientId``. It is found through the extension's
ELF symbol table (not its dynamic one): the runtime address of an exported symbol minus its
symbol-table value is the load base, and base + the array's value is the array.

What this costs in fragility, and what guards each part. Any failed guard: :func:`open_capi`
returns None and the plant takes pybullet's functions, with no error; ``kernel_name`` (and the
log's ``kernel_path``) says which path ran.

* A private name: ``sPhysicsClients1`` must be in the ``.symtab`` of the loaded extension file,
  with the size of 1024 pointers. A stripped build (pip wheels are not stripped today), a
  renamed or resized array, or a non-ELF platform fails :func:`_symbols`. The load base is
  confirmed by dladdr on two exported symbols (``bind``).
* Bullet's public structs and enums (SharedMemoryPublic.h: b3ContactPointData, the status
  types, CONTROL_MODE_TORQUE), compiled into _bullet_capi.c, and the prototypes of the
  b3* functions used (unchanged since 2017): trusted only at ``SHARED_MEMORY_MAGIC_NUMBER`` ==
  :data:`API_VERSION` (``pybullet.getAPIVersion()``, which Bullet bumps at incompatible changes
  of those structures; pybullet 3.2.x has kept 202010061).
* Behaviour, checked at construction: one state read, bit for bit against pybullet's three
  calls; the first non-empty contact set against ``getContactPoints`` (every field foot_contact
  uses, in order; a difference turns the C path off for good, PyBulletPlant._ground_count). The
  torque and step commands cannot be compared before a run without changing it: the torque
  command's status is checked at every call (RuntimeError if Bullet refuses it), the step's is
  ignored as pybullet ignores it; the whole-run tests compare both.
* What no guard can catch: a wrong pointer that still passes these checks would crash the
  process rather than raise. The checks make that need a pybullet build that keeps the magic
  number, the symbol, its size and the exported addresses yet changes what they mean.
* Lifetime: the handle dies with the connection; PyBulletPlant.close drops :class:`CapiIO`
  before disconnecting, and every call asks ``b3CanSubmitCommand`` first, as pybullet's own
  getPhysicsClient does.

``BALANCECTL_PYBULLET_IO=python`` (or ``PyBulletPlant(..., capi=False)``) forces pybullet's
functions.
"""

from __future__ import annotations

import functools
import math
import mmap
import os
from typing import Any

import numpy as np

try:
    from balancectl.sim import _bullet_capi
except ImportError:  # pragma: no cover - a source tree without the built extension
    _bullet_capi = None  # type: ignore[assignment]

API_VERSION = 202010061  # SharedMemoryPublic.h's SHARED_MEMORY_MAGIC_NUMBER that the C file matches
ENV = "BALANCECTL_PYBULLET_IO"  # "python": never the C path
CLIENTS = "sPhysicsClients1"  # pybullet.c: static b3PhysicsClientHandle sPhysicsClients1[1024]
CLIENTS_SIZE = 1024 * 8
EXPORTED = ("PyInit_pybullet", "b3SubmitClientCommandAndWaitStatus")
POINT_FIELDS = 15  # _bullet_capi.contacts' columns per point


def _elf_symbols(path: str, names: tuple[str, ...]) -> dict[str, tuple[int, int]]:
    """(value, size) of the named symbols in the ELF symbol table (.symtab) of a 64-bit
    little-endian shared object; {} when it is not one or has no symbol table (stripped)."""
    with open(path, "rb") as f, mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as mm:
        if mm[:4] != b"\x7fELF" or mm[4] != 2 or mm[5] != 1:  # ELFCLASS64, ELFDATA2LSB
            return {}
        shoff = int.from_bytes(mm[0x28:0x30], "little")
        shentsize = int.from_bytes(mm[0x3A:0x3C], "little")
        shnum = int.from_bytes(mm[0x3C:0x3E], "little")
        sections = np.frombuffer(
            mm[shoff : shoff + shnum * shentsize],
            dtype=np.dtype(
                [
                    ("name", "<u4"),
                    ("type", "<u4"),
                    ("flags", "<u8"),
                    ("addr", "<u8"),
                    ("offset", "<u8"),
                    ("size", "<u8"),
                    ("link", "<u4"),
                    ("info", "<u4"),
                    ("align", "<u8"),
                    ("entsize", "<u8"),
                ]
            ),
        )
        symtabs = np.flatnonzero(sections["type"] == 2)  # SHT_SYMTAB
        if len(symtabs) != 1:
            return {}
        sym = sections[symtabs[0]]
        strtab = sections[int(sym["link"])]
        s0, s1 = int(strtab["offset"]), int(strtab["offset"] + strtab["size"])
        strings = mm[s0:s1]
        o0 = int(sym["offset"])
        table = np.frombuffer(
            mm[o0 : o0 + int(sym["size"])],
            dtype=np.dtype(
                [
                    ("name", "<u4"),
                    ("info", "u1"),
                    ("other", "u1"),
                    ("shndx", "<u2"),
                    ("value", "<u8"),
                    ("size", "<u8"),
                ]
            ),
        )
    found: dict[str, tuple[int, int]] = {}
    for name in names:
        key = b"\0" + name.encode() + b"\0"
        at = strings.find(key)
        while at >= 0:  # a name can also end a longer one: find the string table entry itself
            hits = np.flatnonzero((table["name"] == at + 1) & (table["shndx"] != 0))
            if len(hits) == 1:
                found[name] = (int(table["value"][hits[0]]), int(table["size"][hits[0]]))
                break
            at = strings.find(key, at + 1)
    return found


@functools.lru_cache(maxsize=4)
def _symbols(path: str, mtime_ns: int, size: int) -> tuple[int, int, int] | None:
    """Symbol-table offsets (PyInit_pybullet, b3SubmitClientCommandAndWaitStatus, the clients
    array) of the pybullet extension file (keyed by its identity), or None."""
    try:
        found = _elf_symbols(path, (*EXPORTED, CLIENTS))
    except (OSError, ValueError, IndexError):  # IndexError: a malformed table (a bad sh_link)
        return None
    if len(found) != 3 or found[CLIENTS][1] != CLIENTS_SIZE:
        return None
    return found[EXPORTED[0]][0], found[EXPORTED[1]][0], found[CLIENTS][0]


@functools.lru_cache(maxsize=4)
def _bind(path: str, mtime_ns: int, size: int) -> int:
    """The address of pybullet's clients array in this process (0: not found)."""
    offsets = _symbols(path, mtime_ns, size)
    if offsets is None or _bullet_capi is None:
        return 0
    return int(_bullet_capi.bind(path, *offsets))


def clients_array(pybullet: Any) -> int:
    """The address of the loaded pybullet's client-handle array, or 0 when this pybullet is not
    one the C path supports."""
    if _bullet_capi is None or pybullet.getAPIVersion() != API_VERSION:
        return 0
    path = os.path.realpath(pybullet.__file__)
    try:
        st = os.stat(path)
    except OSError:
        return 0
    return _bind(path, st.st_mtime_ns, st.st_size)


class CapiIO:
    """The C path of one plant: the client handle, the body's index maps and the buffers."""

    def __init__(
        self,
        handle: int,
        body: int,
        plane: int,
        q_index: list[int],
        u_index: list[int],
        client_id: int,
    ) -> None:
        self.h, self.body, self.plane, self.client_id = handle, body, plane, client_id
        self.n = len(q_index)
        self.q_index = np.asarray(q_index, dtype=np.int32)
        self.u_index = np.asarray(u_index, dtype=np.int32)
        self.raw = np.empty(13 + 2 * self.n)
        self._grow(64)
        self.contacts_verified = False
        self.wrench = np.empty(6)

    def _grow(self, capacity: int) -> None:
        self.points = np.zeros((capacity, POINT_FIELDS))
        self.links = np.zeros(capacity, dtype=np.int32)

    def read_state(
        self, R_B_inertial: np.ndarray, p_B_inertial: np.ndarray, out: np.ndarray
    ) -> bool:
        """_bullet_capi.read_state: ``out`` converted (True), or only ``self.raw`` (False)."""
        return _bullet_capi.read_state(
            self.client_id,
            self.body,
            self.q_index,
            self.u_index,
            R_B_inertial,
            p_B_inertial,
            self.raw,
            out,
        )

    def raw_state(self) -> tuple:
        """``self.raw`` as pybullet's (pos, orn, lin, ang, joint states) tuples."""
        r, n = self.raw.tolist(), self.n
        js = tuple((r[13 + i], r[13 + n + i]) for i in range(n))
        return tuple(r[0:3]), tuple(r[3:7]), tuple(r[7:10]), tuple(r[10:13]), js

    def apply_torques(self, tau: np.ndarray) -> None:
        _bullet_capi.apply_torques(self.client_id, self.body, self.u_index, tau)

    def step(self) -> None:
        _bullet_capi.step(self.client_id)

    def ground_points(self) -> int:
        """The robot's contact points with the ground now, into self.points / self.links."""
        if self.plane < 0:
            return 0
        n = _bullet_capi.contacts(self.client_id, self.body, self.plane, self.points, self.links)
        if n > len(self.links):
            self._grow(2 * n)
            n = _bullet_capi.contacts(
                self.client_id, self.body, self.plane, self.points, self.links
            )
        return n

    def foot_wrench(self, n: int, link: int, p_sole: np.ndarray) -> tuple[np.ndarray, int]:
        """(f, m) (6,) at ``p_sole`` summed over the link's points, and their number."""
        count = _bullet_capi.foot_wrench(self.points, self.links, n, link, p_sole, self.wrench)
        return self.wrench.copy(), count

    def verify_contacts(self, pybullet: Any, n: int) -> bool:
        """Whether the ``n`` buffered points are pybullet's ``getContactPoints`` now, in its order,
        every field that foot_contact reads, bit for bit (True from then on: checked once)."""
        points = pybullet.getContactPoints(
            bodyA=self.body, bodyB=self.plane, physicsClientId=self.client_id
        )
        self.contacts_verified = self._same_points(n, points)
        return self.contacts_verified

    def _same_points(self, n: int, points: tuple) -> bool:
        if n != len(points):
            return False
        for i, c in enumerate(points):
            ours = self.points[i].tolist()
            theirs = [*c[6], *c[7], c[9], c[10], *c[11], c[12], *c[13]]
            if int(self.links[i]) != c[3] or not _same_bits(ours, theirs):
                return False
        return True


def _same_bits(a: list[float], b: list[float]) -> bool:
    """Equal as IEEE doubles (NaN equal to NaN; -0.0 apart from 0.0)."""
    return len(a) == len(b) and all(
        x == y and math.copysign(1.0, x) == math.copysign(1.0, y) or (x != x and y != y)
        for x, y in zip(a, b, strict=True)
    )


def open_capi(
    pybullet: Any,
    client_id: int,
    body: int,
    plane: int,
    joint_indices: list[int],
    q_index: list[int],
    u_index: list[int],
) -> CapiIO | None:
    """The C path for a body of a pybullet connection, verified, or None (the Python path).

    ``joint_indices``: pybullet's joint indices in balancectl's order; ``q_index``, ``u_index``:
    their entries of Bullet's actual-state arrays (getJointInfo's qIndex and uIndex)."""
    if os.environ.get(ENV, "").strip().lower() == "python":
        return None
    clients = clients_array(pybullet)
    if not clients:
        return None
    handle = int(_bullet_capi.client(clients, client_id))
    if not handle:
        return None
    io = CapiIO(handle, body, plane, q_index, u_index, client_id)
    try:  # one state read both ways, bit for bit (the base and every joint)
        io.read_state(np.eye(3), np.zeros(3), np.empty(25 + 2 * io.n))
        n = io.ground_points()
    except (RuntimeError, ValueError, TypeError):
        return None
    pos, orn = pybullet.getBasePositionAndOrientation(body, physicsClientId=client_id)
    lin, ang = pybullet.getBaseVelocity(body, physicsClientId=client_id)
    js = pybullet.getJointStates(body, joint_indices, physicsClientId=client_id)
    theirs = [*pos, *orn, *lin, *ang, *(j[0] for j in js), *(j[1] for j in js)]
    if not _same_bits(io.raw.tolist(), theirs):
        return None
    if n and not io.verify_contacts(pybullet, n):
        return None
    return io
