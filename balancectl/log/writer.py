"""``LogWriter``: writes one run to ``run.h5`` in blocks, so that a crash leaves a readable log.

Crash safety, and why it is done this way
-----------------------------------------
The requirement: ``kill -9`` of the writing process at any moment leaves a file that h5py opens,
that holds every block flushed so far and whose ``/status`` says ``interrupted``. Measured with
h5py 3.16 / HDF5 2.0 and h5py 3.12 / HDF5 1.14.4:

* A file written with ``libver="latest"`` but without SWMR cannot be opened at all after a kill
  (``file is already open for write (may use <h5clear file> ...)``): its superblock keeps the
  "open for write" flag. ``HDF5_USE_FILE_LOCKING=FALSE`` or ``locking=False`` do not help.
* A file in SWMR-write mode keeps a "SWMR writer" flag instead, and a reader that opens it with
  ``swmr=True`` reads it; SWMR also orders HDF5's own metadata writes and never reuses freed file
  space, so the last consistent state survives a kill in the middle of a write. A non-SWMR file
  (old superblock) survived our kills too, but HDF5 promises nothing there (a metadata cache
  eviction between flushes may overwrite what a flush had made consistent). So: SWMR.

SWMR forbids creating datasets once it is on, and the datasets are created lazily on the first
``append``. Three steps therefore keep the file at ``path`` readable at every moment:

1. ``__init__`` writes the static content (root attributes, ``/scenario``, ``/model``,
   ``/disturbances``, ``/status`` = interrupted) to ``<path>.part``, closes it (clean file) and
   renames it to ``path``.
2. The first ``append`` writes the static content again to ``<path>.part``, creates every time
   series (shape ``(0, ...)``), switches SWMR on and only then renames the file over ``path``.
   A kill before the rename leaves the clean file of step 1 (plus a stale ``.part``).
3. Each flush writes the block to every dataset (``/time`` last), calls ``file.flush()``, *then*
   sets ``/status`` ``t_end`` to the block's last time and flushes again. ``t_end`` is thus a
   commit mark that never runs ahead of the data on disk; the reader truncates every series to
   the rows with ``time <= t_end`` and to their common length.

``tests/test_log_crash.py`` kills a writer of 25 realistic datasets (blocks of 50 rows, so that it
spends most of its time inside HDF5 writes) at five moments, and once right at file creation;
``BALANCECTL_CRASH_KILLS=120`` ran 120 moments on HDF5 2.0 and 30 on HDF5 1.14.4: every log
opened, said ``interrupted``, and held whole blocks with exactly the values written.

One writer per path: the writer holds the path's claim (``claim.py``, a ``flock``'d
``run.h5.lock``) until it is closed, or the runner passes its own (``claim=``), held for the whole
run; readers take a SWMR-flagged log without a live claim for a crash log and repair it.

A full disk: HDF5 cannot recover from a failed write (its close then fails again and again, and
HDF5 2.0 crashed in H5Fflush/H5Fclose). So (1) the static content and the empty datasets are
built in memory (the core driver) and written to ``.part`` by plain Python I/O, where ENOSPC is a
clean OSError; (2) before each block, and before the final ``/status``, the room HDF5 may need
(the raw size of the chunks it rewrites + ``SPACE_MARGIN``) is reserved past the end of the
file (``_reserve``: fallocate keeping the size), and a full disk stops the writer before HDF5
writes anything (``close`` then writes ``/status`` error with the reason, and ``/metrics``);
(3) if an HDF5 write fails anyway (no fallocate), the handle is abandoned (``space.abandon``): nothing
more is written through it. The file then holds what HDF5 had written; measured on a 250 kB
tmpfs, HDF5 had already committed the index of the chunk it could not write, so those rows (up
to a chunk) read as NaN and the reader drops them. Each raises one ``LogWriteError`` naming the
file.

Attributes stay attributes, as DESIGN.md says: HDF5 1.14.4 and 2.0 both let a SWMR writer modify
and create attributes (checked: the ``t_end`` float, the status strings, 60 metrics, which moves
them to dense storage). Should an HDF5 build refuse, ``close`` closes the file and writes the
final attributes after reopening it without SWMR.

Write cost (2 cores, realistic 30-dataset rows, block of 500 rows): ``lzf`` + shuffle takes about
half the flush time of ``gzip`` level 1 + shuffle (7.8 ms against 14.4 ms per block) for a file
5 % larger, so the default is ``lzf``. lzf ships with h5py; a reader without h5py (MATLAB, C++)
needs the lzf filter plugin, and ``compression="gzip"`` is there for such users.

Checksums: every time series carries HDF5's Fletcher-32 filter after its compression (a
checksum of each chunk's stored bytes, checked by HDF5 whenever it reads the chunk), and every
static dataset the sha256 of its content in its attribute ``sha256`` (``checksum.py``: those are
variable-length strings for the most part, whose bytes no filter covers); ``close`` stores the
sha256 of every object's attributes last, in ``/status`` ``attrs_sha256`` (their texts live in
HDF5's global heap, unchecked by HDF5). ``RunLog`` checks all three when it opens a log. Their
cost per row: ``log_checksum_us_per_row`` in ``make bench``.

Determinism: nothing random or wall-clock is stored in a dataset (``track_times=False``); only
the ``created_utc`` attribute and wall-clock signals (``control/solve_time``) differ between two
identical runs on one machine and checkout. Block boundaries depend on the wall clock
(``flush_seconds``) but data do not.

Provenance (``provenance.py``): the git dirty flag and diff hash, host name and CPU as root
attributes, and ``/provenance`` (the ``--set`` overrides as given, ``pip freeze``, the diff, the
untracked files, platform, argv), written with the static content; it describes the machine and
the code, so ``dataset_digest`` leaves it out. ``close`` also writes ``metrics.json`` beside the log
(``metrics_json_path``): status, reason, t_end, rows and ``/metrics``, NaN as null.

The modules, by responsibility: this one (``LogWriter``: the order of the steps above, rows in,
blocks out, close), ``layout.py`` (the static content and every dataset's layout, checked),
``blocks.py`` (the row buffers and a block's writes), ``space.py`` (room reserved before HDF5
writes, the one-line errors, an abandoned handle), ``checksum.py`` (the seals) and ``final.py``
(the final ``/status``, ``/metrics`` and ``metrics.json``).
"""

from __future__ import annotations

import errno
import math
import os
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any

import h5py
import numpy as np

from balancectl.errors import (
    BalancectlError,
    LogFormatError,
    LogWriteError,
    OutputLocationError,
    UnknownNameError,
)
from balancectl.log import blocks, final, schema, space
from balancectl.log.checksum import seal_attrs
from balancectl.log.claim import OutputClaim
from balancectl.log.final import metrics_json_path
from balancectl.log.layout import (
    COMPRESSIONS,
    LIBVER,
    AttrValue,
    StaticContent,
    attr_value,
    create_series,
    git_commit,
    memory_file,
    memory_file_from,
    series_filters,
    series_layout,
)
from balancectl.log.provenance import Provenance
from balancectl.log.schema import RunStatus, SignalSpec

__all__ = ["LIBVER", "AttrValue", "LogWriter", "git_commit", "metrics_json_path"]


class LogWriter:
    """Writes one run log. See the module docstring for the crash-safety design.

    ``signals`` passed to :meth:`append` are keyed by dataset path (``"state/joint_positions"``,
    ``"contacts/l_sole/wrench"``, ``"controller/I_H"``). The first row fixes the set of keys and
    each per-tick shape; standard signals of ``schema.SIGNAL_SPECS`` must have their documented
    shape. ``signal_specs`` gives units and a description for signals outside that table.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        attrs: Mapping[str, AttrValue],
        joint_names: Sequence[str],
        foot_names: Sequence[str],
        scenario_resolved_yaml: str,
        scenario_source_yaml: str,
        urdf: str,
        pushes: Sequence[Mapping[str, Any]],
        block_rows: int = 500,
        flush_seconds: float = 1.0,
        compression: str = "lzf",
        fletcher32: bool = True,
        signal_specs: Mapping[str, SignalSpec] | None = None,
        overrides: Sequence[str] = (),
        provenance: Provenance | None = None,
        claim: OutputClaim | None = None,
    ) -> None:
        """``overrides``: the ``--set KEY=VALUE`` texts of the run, kept in ``/provenance``;
        ``provenance``: given instead of collected now (``provenance.collect(overrides)``)."""
        self.path = Path(path)
        self._part = self.path.with_name(self.path.name + ".part")
        _check_options(block_rows, flush_seconds, compression)
        self._block_rows = block_rows
        self._flush_seconds = float(flush_seconds)
        self._compression = compression
        self._fletcher32 = bool(fletcher32)  # False only to measure its cost (benchmarks/)
        self._static = StaticContent.build(
            attrs=attrs,
            joint_names=joint_names,
            foot_names=foot_names,
            scenario_resolved_yaml=scenario_resolved_yaml,
            scenario_source_yaml=scenario_source_yaml,
            urdf=urdf,
            pushes=pushes,
            signal_specs=signal_specs,
            overrides=overrides,
            provenance=provenance,
        )
        self._metrics: dict[str, AttrValue] = {}
        self._header: tuple[str, str, bytes] | None = None  # see _write_static_file
        self._init_state(block_rows)
        # One writer per path for the whole run (claim.py); a caller (the runner) may hold it.
        self._claim = claim if claim is not None else OutputClaim(self.path)
        self._owns_claim = claim is None
        self._claim.acquire()
        try:
            self._write_static_file(RunStatus.INTERRUPTED.value, schema.REASON_NO_FINAL_STATUS)
        except BaseException:
            self._release()
            raise

    def _init_state(self, block_rows: int) -> None:
        """No file open, no row buffered or written yet."""
        self._file: h5py.File | None = None
        self._status: h5py.Group | None = None
        self._series: blocks.Series = []  # /time last
        self._buf_items: list[tuple[str, np.ndarray]] = []
        self._vector_rows: list[tuple[str, list[np.ndarray]]] = []  # (key, views of each row)
        self._scalar_bufs: list[tuple[str, np.ndarray]] = []  # (T,) signals
        self._keys: tuple[str, ...] = ()
        self._time_buf = np.empty(block_rows, dtype=np.float64)
        self._n_buf = 0  # rows buffered, not yet written
        self._n_rows = 0  # rows on disk
        self._last_t = -np.inf  # [s] time of the last appended row
        self._t_end = np.nan  # [s] time of the last row on disk
        self._flush_deadline = np.inf
        self._closed = False
        self._failed: LogWriteError | None = None  # writing failed: no more rows
        self._broken = False  # ... inside HDF5: the handle must not write again

    # ------------------------------------------------------------------ rows
    def append(self, t: float, signals: Mapping[str, Any]) -> None:
        """Add one log row at time ``t`` [s]; written to disk every block or ``flush_seconds``."""
        if self._closed:
            raise BalancectlError(f"{self.path}: the log is closed")
        if self._failed is not None:
            raise self._failed
        if not t > self._last_t:  # also rejects NaN
            raise LogFormatError(
                f"{self.path}: time must increase strictly, got t={t!r} after t={self._last_t!r}"
            )
        if self._file is None:
            self._start_series(signals)
        elif len(signals) != len(self._keys):
            raise self._key_error(signals)
        i = self._n_buf
        try:
            # Assigning through a prepared row view costs half of ``buf[i] = value``.
            for key, rows in self._vector_rows:
                rows[i][...] = signals[key]
            for key, buf in self._scalar_bufs:
                buf[i] = signals[key]
        except KeyError:
            raise self._key_error(signals) from None
        except (ValueError, TypeError) as exc:
            raise self._value_error(t, signals, exc) from exc
        self._time_buf[i] = t
        self._last_t = t
        self._n_buf = i + 1
        if self._n_buf == self._block_rows or time.monotonic() >= self._flush_deadline:
            self._flush()

    def written(self, key: str) -> np.ndarray:
        """Every row of signal ``key`` appended so far (flushed first), as read back from the file:
        what the summary metrics are computed from (balancectl.analysis.metrics). A signal never
        appended gives an empty array."""
        self._check_open()
        if self._file is None or self._broken:  # nothing more through a failed HDF5 handle
            return np.empty(0)
        if self._failed is None:
            self._flush()
        return self._file[key][: self._n_rows]

    def set_metrics(self, metrics: Mapping[str, AttrValue]) -> None:
        """Record summary numbers; written as ``/metrics`` attributes by :meth:`close`."""
        self._check_open()
        for key, value in metrics.items():
            self._metrics[key] = attr_value("metrics", key, value)

    def flush(self) -> None:
        """Write the buffered rows now (normally done every block or ``flush_seconds``)."""
        self._check_open()
        if self._file is not None:
            self._flush()

    # ----------------------------------------------------------------- close
    def close(self, status: str, reason: str = "") -> None:
        """Write the remaining rows, the final ``/status`` and ``/metrics``; close; then write
        ``metrics.json`` beside the log. Idempotent."""
        if self._closed:
            return
        if status not in schema.STATUSES:
            raise UnknownNameError("status", str(status), schema.STATUSES, where=str(self.path))
        status = RunStatus(status).value
        failed_before = self._failed
        written: tuple[str, str] | None = None  # the final status and reason, once on disk
        try:
            if self._file is None:
                written = self._close_static(status, reason)
            else:
                written = self._close_series(self._file, status, reason)
        finally:
            self._closed = True
            self._file = self._status = None
            self._series = []
            if written is not None:
                try:
                    self._write_metrics_json(*written)
                except OSError:  # a full disk: the log's /metrics hold the same numbers
                    part = self.metrics_json_path
                    part.with_name(part.name + ".part").unlink(missing_ok=True)
            self._release()
        if self._failed is not None and self._failed is not failed_before:
            raise self._failed

    def _close_static(self, status: str, reason: str) -> tuple[str, str] | None:
        """No time series: rewrite the small static file, atomically; the final status and
        reason written, or None (the header of ``__init__`` stays: status interrupted)."""
        if self._failed is None:
            self._write_static_file(status, reason, self._metrics, final=True)
            return status, reason
        try:  # the datasets could not be created: the header says why, if it can
            self._write_static_file(RunStatus.ERROR.value, str(self._failed), final=True)
        except LogWriteError:
            return None
        return RunStatus.ERROR.value, str(self._failed)

    def _close_series(self, f: h5py.File, status: str, reason: str) -> tuple[str, str] | None:
        """The last rows, then the final attributes (a failed write: status error with the
        reason); the final status and reason written, or None (the log stays as after kill -9:
        its committed rows, status interrupted; ``self._failed`` says why)."""
        if self._failed is None:
            try:
                self._flush()
            except LogWriteError:
                pass  # self._failed says why
        if self._failed is not None:
            status = RunStatus.ERROR.value
            if str(self._failed) not in reason:
                reason = f"{self._failed}; {reason}".rstrip("; ")
        if self._broken:
            # The file on disk holds the last committed block, like after kill -9; writing
            # through this handle again could commit rows that never reached the disk.
            space.abandon(f)
            return None
        try:
            self._reserve(0, None, "the final /status", space.FINAL_ROOM)
        except LogWriteError:
            # No room for the final /status: the log stays as after kill -9 (its
            # committed rows, status interrupted); the error says why.
            self._broken = True
            space.abandon(f)
            return None
        try:
            self._write_final(status, reason)
        except space.H5_WRITE_ERRORS as exc:
            self._broken = True
            space.abandon(f)
            self._failed = self._failed or self._write_error(exc, "the final /status")
            return None
        return status, reason

    @property
    def metrics_json_path(self) -> Path:
        """Where :meth:`close` writes the metrics as JSON (``schema.METRICS_JSON``)."""
        return metrics_json_path(self.path)

    def _write_metrics_json(self, status: str, reason: str) -> None:
        data = {
            "log": self.path.name,
            "status": status,
            "reason": reason,
            "t_end": self._t_end,
            "rows": self._n_rows,
            "metrics": self._metrics,
        }
        final.write_metrics_json(self.metrics_json_path, data)

    def __enter__(self) -> LogWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        """Close with ``completed`` (unless closed already), ``error`` or ``interrupted``."""
        if self._closed:
            return
        if exc is None:
            self.close(RunStatus.COMPLETED.value)
        elif isinstance(exc, KeyboardInterrupt):
            self.close(RunStatus.INTERRUPTED.value, schema.REASON_CTRL_C)
        elif isinstance(exc, Exception):
            self.close(RunStatus.ERROR.value, f"{type(exc).__name__}: {exc}")
        else:  # SystemExit, GeneratorExit
            self.close(RunStatus.INTERRUPTED.value, f"{type(exc).__name__}: {exc}")

    # ------------------------------------------------------------- internals
    def _check_open(self) -> None:
        if self._closed:
            raise BalancectlError(f"{self.path}: the log is closed")

    def _release(self) -> None:
        if self._owns_claim:
            self._claim.release()

    # --------------------------------------------------- space, failed writes (space.py)
    def _write_error(self, exc: BaseException, what: str) -> LogWriteError:
        """The one-line error of a failed write; the caller raises it."""
        return space.write_error(self.path, self._t_end, exc, what)

    def _check_space(
        self, need: int, t: float | None, what: str = "", margin: int | None = None
    ) -> None:
        """Stop when the disk has less than ``need`` + ``margin`` (SPACE_MARGIN) bytes free."""
        margin = space.SPACE_MARGIN if margin is None else margin
        free = self._free_bytes()
        if free is not None and free < need + margin:
            raise self._disk_full(free, need + margin, t, what)

    def _free_bytes(self) -> int | None:
        return space.free_bytes(self.path.parent)

    def _reserve(
        self, need: int, t: float | None, what: str = "", margin: int | None = None
    ) -> None:
        """Reserve ``need`` + ``margin`` bytes past the end of the open file before HDF5
        writes (``fallocate`` with ``FALLOC_FL_KEEP_SIZE``: disk blocks without a change of
        size, which HDF5 would take for file content): the writes of a flush then land in space
        the file owns,
        and a full disk is found here, race-free, before HDF5 has written anything (after a
        failed write HDF5 may already have committed the index of a chunk it could not write:
        the rows of that chunk were read back as NaN). Without fallocate: the statvfs check."""
        margin = space.SPACE_MARGIN if margin is None else margin
        fd = self._file.id.get_vfd_handle() if self._file is not None else None
        if not isinstance(fd, int) or fd < 0:
            self._check_space(need, t, what, margin)
            return
        try:
            space.fallocate_keep_size(fd, os.fstat(fd).st_size, need + margin)
        except OSError as exc:
            if exc.errno in space.NO_ROOM:
                raise self._disk_full(self._free_bytes(), need + margin, t, what) from None
            self._check_space(need, t, what, margin)  # EOPNOTSUPP, EINVAL: no fallocate

    def _disk_full(
        self, free: int | None, need: int, t: float | None, what: str = ""
    ) -> LogWriteError:
        self._failed = space.disk_full(self.path, self._t_end, free, need, t, what)
        return self._failed

    # ------------------------------------------------ the file at path (steps 1 and 2)
    def _write_static_file(
        self,
        status: str,
        reason: str,
        metrics: Mapping[str, AttrValue] | None = None,
        final: bool = False,
    ) -> None:
        """The static content alone at ``path``, written to ``.part`` and renamed (atomic);
        ``final``: the closed log's, its attributes sealed (``seal_attrs``)."""
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputLocationError(self.path.parent, exc) from exc
        self._check_space(2 * self._static.text_bytes(), None)
        with memory_file(f"{self._part}.memory") as mem:
            self._static.write(mem, status, reason, self._t_end, metrics)
            if final:
                seal_attrs(mem)
            mem.flush()
            image = mem.id.get_file_image()
        self._write_part(image, "the log's header")
        os.replace(self._part, self.path)
        if not final and metrics is None and math.isnan(self._t_end):
            # the header the first row starts from (_start_series), kept with what it says
            self._header = (status, reason, image)

    def _write_part(self, image: bytes, what: str) -> None:
        """``image`` to ``<path>.part``, synced; LogWriteError (the part removed) on failure."""
        try:
            fd = os.open(self._part, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_CLOEXEC, 0o644)
        except OSError as exc:
            if exc.errno in (errno.EACCES, errno.EPERM, errno.EROFS, errno.ENOTDIR):
                raise OutputLocationError(self._part.parent, exc) from exc
            self._failed = self._write_error(exc, what)
            raise self._failed from exc
        try:
            view = memoryview(image)
            while view:
                view = view[os.write(fd, view) :]
            os.fsync(fd)
        except OSError as exc:
            os.close(fd)
            self._part.unlink(missing_ok=True)
            self._failed = self._write_error(exc, what)
            raise self._failed from exc
        os.close(fd)

    def _start_series(self, signals: Mapping[str, Any]) -> None:
        """First row: fix keys and shapes, create every dataset, switch SWMR on."""
        self._check_open()
        layout = [series_layout(self.path, self._static, key, v) for key, v in signals.items()]
        # Built in memory, written to .part by plain Python I/O, opened, SWMR on, renamed: a
        # full disk fails a Python write (a clean OSError), never HDF5's own flush or close.
        status, reason = RunStatus.INTERRUPTED.value, schema.REASON_NO_FINAL_STATUS
        header = self._header
        # the static content as the header file has it (the same call's bytes, kept by
        # _write_static_file): opened from its image, not written again (~15 ms of HDF5 calls)
        reuse = header is not None and header[:2] == (status, reason) and math.isnan(self._t_end)
        name = f"{self._part}.memory"
        with memory_file_from(name, header[2]) if reuse and header else memory_file(name) as mem:
            if not reuse:
                self._static.write(mem, status, reason, self._t_end)
            filters = series_filters(self._compression, self._fletcher32)
            create_series(mem, layout, self._block_rows, filters)
            mem.flush()
            image = mem.id.get_file_image()
        self._write_part(image, "the log's datasets")
        f, series, buf_items = self._open_swmr(layout)
        os.replace(self._part, self.path)
        self._file = f
        self._status = f[schema.STATUS_GROUP]
        self._series = series
        self._buf_items = buf_items
        self._vector_rows = [(key, list(buf)) for key, buf in buf_items if buf.ndim > 1]
        self._scalar_bufs = [(key, buf) for key, buf in buf_items if buf.ndim == 1]
        self._keys = tuple(signals)
        self._flush_deadline = time.monotonic() + self._flush_seconds

    def _open_swmr(
        self, layout: list[Any]
    ) -> tuple[h5py.File, blocks.Series, list[tuple[str, np.ndarray]]]:
        """``.part`` opened, its series with their buffers, SWMR switched on (LogWriteError,
        the part removed, when HDF5 cannot)."""
        try:
            f = h5py.File(self._part, "r+", libver=LIBVER)
        except OSError as exc:
            self._part.unlink(missing_ok=True)
            self._failed = self._write_error(exc, "the log's datasets")
            raise self._failed from exc
        try:
            series, buf_items = blocks.open_series(f, layout, self._time_buf, self._block_rows)
            f.swmr_mode = True
        except space.H5_WRITE_ERRORS as exc:
            space.abandon(f)
            self._part.unlink(missing_ok=True)
            self._failed = self._write_error(exc, "the log's datasets")
            raise self._failed from exc
        except BaseException:
            f.close()
            raise
        return f, series, buf_items

    # ------------------------------------------------------------- a block (step 3)
    def _flush(self) -> None:
        """Write the buffered rows, flush, then advance the ``t_end`` commit mark and flush.

        Re-running it after an interruption (Ctrl-C between two datasets) redoes the same writes:
        the row counters change only once every dataset holds the block.
        """
        k = self._n_buf
        if self._failed is not None:
            raise self._failed
        if k and self._file is not None and self._status is not None:
            n0 = self._n_rows
            # SPACE_MARGIN covers the metadata beyond the chunks' raw bytes
            self._reserve(blocks.block_bytes(self._series, n0, k, self._block_rows), self._last_t)
            try:
                blocks.write_rows(self._series, n0, k)
                self._file.flush()
                t_end = float(self._time_buf[k - 1])
                self._status.attrs[schema.STATUS_ATTR_T_END] = t_end
                self._file.flush()
            except space.H5_WRITE_ERRORS as exc:
                self._broken = True
                self._failed = self._write_error(
                    exc, f"the block ending at t = {self._last_t:.3f} s"
                )
                raise self._failed from exc
            self._n_rows, self._n_buf, self._t_end = n0 + k, 0, t_end
        self._flush_deadline = time.monotonic() + self._flush_seconds

    def _write_final(self, status: str, reason: str) -> None:
        if self._file is None or self._status is None:
            raise BalancectlError(f"{self.path}: internal error, the log file is not open")
        try:
            final.set_final_attrs(
                self._status, self._file, status, reason, self._t_end, self._metrics
            )
        except Exception:  # an HDF5 build that forbids attributes under SWMR
            self._file.close()
            with h5py.File(self.path, "r+", libver=LIBVER) as f:
                final.set_final_attrs(
                    f[schema.STATUS_GROUP], f, status, reason, self._t_end, self._metrics
                )
        else:
            self._file.close()

    # ------------------------------------------------------------ bad rows
    def _key_error(self, signals: Mapping[str, Any]) -> LogFormatError:
        missing = [k for k in self._keys if k not in signals]
        unexpected = [k for k in signals if k not in self._keys]
        return LogFormatError(
            f"{self.path}: the signals of a row must be those of the first row;"
            f" missing: {missing}, unexpected: {unexpected}"
        )

    def _value_error(self, t: float, signals: Mapping[str, Any], exc: Exception) -> LogFormatError:
        for key, buf in self._buf_items:
            if key not in signals:
                return self._key_error(signals)
            shape = np.shape(signals[key])
            if shape != buf.shape[1:]:
                return LogFormatError(
                    f"{self.path}: signal {key!r} at t={t}: value of shape {shape} does not fit"
                    f" the per-tick shape {buf.shape[1:]} of the first row"
                )
        for key, buf in self._buf_items:
            try:
                np.asarray(signals[key], dtype=buf.dtype)
            except (ValueError, TypeError) as err:
                return LogFormatError(f"{self.path}: signal {key!r} at t={t}: {err}")
        return LogFormatError(f"{self.path}: a signal at t={t} cannot be stored: {exc}")


def _check_options(block_rows: int, flush_seconds: float, compression: str) -> None:
    """The writer's own options (BalancectlError)."""
    if isinstance(block_rows, bool) or not isinstance(block_rows, int) or block_rows < 1:
        raise BalancectlError(f"block_rows must be a positive integer, got {block_rows!r}")
    if not flush_seconds > 0:
        raise BalancectlError(f"flush_seconds must be positive, got {flush_seconds!r}")
    if compression not in COMPRESSIONS:
        raise BalancectlError(f"unknown compression {compression!r}; use one of {COMPRESSIONS}")
