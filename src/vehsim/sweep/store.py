"""Sweep results in one HDF5 file, written so that a crash never corrupts what is there.

HDF5 is not crash-safe when a writer dies mid-update: the library keeps metadata (B-trees,
heaps, the superblock) in a cache and a ``SIGKILL`` between two flushes can leave a file that no
longer opens, losing every case in it, not just the last. So the results file is never modified
in place. The scheme is a write-ahead journal plus atomic replacement:

1. **Journal.** When a case finishes, its result is appended to this run's journal segment
   ``<out>.journal/<pid>-<id>.log`` as one framed record (magic, length, CRC-32, payload). A
   record torn by a crash fails its length or CRC and is dropped (the case reruns); the records
   before it are intact. A write reaches the operating system at once, so a killed process loses
   nothing; only a power cut can lose the cases since the last commit.
2. **Commit.** Every ``flush_interval_s`` seconds (and at the end) the pending cases are merged:
   the results file is copied to a temporary file in the same folder, the cases are written as
   one slice per column (a case already present, e.g. an earlier failure, is replaced in its
   row), the copy is closed, fsync-ed and ``os.replace``-d over the results file; only then is
   the journal emptied. The results file is always either the previous or the new complete
   version. Being columnar, the file of 10,000 metric-only cases is a few MB, so a commit costs
   milliseconds, and the interval stretches to ten times the last commit's duration, so
   committing a large file (long time series) costs at most ~10 % of the run.
3. **Recovery.** Opening a store removes stale temporary files and merges any journal left by a
   crashed run. Merging is idempotent (one row per case key, and each record carries an attempt
   id), so a crash between the replace and the journal clean-up leaves no duplicate and does not
   count the case as attempted twice.

**Lock.** The writer holds an exclusive open-file-description lock (``F_OFD_SETLK``) on the
results file itself, taken on every new version before it replaces the old one, so a second
sweep writing the same file, also through a symlink or another path, is refused. There is no
lock file to delete. The lock is separate from the ``flock`` HDF5 uses, so readers can open the
file at any time. A writer whose file is deleted or replaced by someone else stops at its next
commit (:class:`StoreError`) instead of writing over it.

**Integrity.** Each row carries a SHA-256 checksum of the case's fields, metrics and series.
Opening a store verifies every row (a damaged case is reported by name and rerun); reading
(:func:`read_results`) refuses a damaged case, naming it.

Layout of the results file (format version 2, columnar; ``n`` cases)::

    /                   attrs: format="vehsim-sweep", format_version=2, sweep_name, kind, spec_toml,
                               specs_json, vehsim_version, created_utc, updated_utc, n_cases,
                               n_done, n_failed
    /cases/<column>     (n,) one dataset per field: key, index, kind, status ("done" | "failed"),
                        params_json, attempts, error, traceback, previous_error, elapsed_s, worker,
                        finished_utc, attempt_id, checksum
    /metrics/<name>     (n,) float64, NaN where a case has no such metric; attr unit
    /series/<name>/data     1-D float64, every case's values back to back (row-major)
    /series/<name>/offset   (n,) int64 start in ``data`` (-1: the case has no such series)
    /series/<name>/shape    (n, 2) int64 rows and columns (1, or 4 for a per-wheel quantity)

Format version 1 (one HDF5 group per case, vehsim before this change) is still read by
:func:`read_results`; resuming a sweep on such a file upgrades it to version 2 in one atomic
replacement.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import errno
import hashlib
import json
import os
import shutil
import struct
import time
import uuid
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from .._version import __version__
from ..io.hdf5 import lock_problem
from .cases import CaseResult
from .spec import Case, SweepSpec

try:  # POSIX locks; elsewhere two writers are not detected
    import fcntl
except ImportError:  # pragma: no cover
    fcntl = None

__all__ = ["SweepStore", "StoredCase", "read_results", "FORMAT", "FORMAT_VERSION", "StoreError",
           "StoreLockedError", "ResultsFileError", "SpecMismatchError"]

FORMAT = "vehsim-sweep"
FORMAT_VERSION = 2

_STR_COLUMNS = ("key", "kind", "status", "params_json", "error", "traceback", "previous_error", "worker",
                "finished_utc", "attempt_id", "checksum")
_INT_COLUMNS = ("index", "attempts")
_FLOAT_COLUMNS = ("elapsed_s",)
_CHUNK = 4096
_MAGIC = b"VSJ2"
_FRAME = struct.Struct("<4sQI")


class StoreError(RuntimeError):
    """The results file cannot be written or read; the message says why and what to do."""


class StoreLockedError(StoreError):
    """Another process is writing the same results file."""


class ResultsFileError(StoreError, ValueError):
    """The results file is not a sweep results file, or is damaged (names the case)."""


class SpecMismatchError(StoreError, ValueError):
    """The results file holds another spec's sweep and ``append`` was not given."""


def _utc_now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


def _fsync_path(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_dir(path: Path) -> None:
    try:
        _fsync_path(path)
    except OSError:  # pragma: no cover - not supported on every platform
        pass


def _vehsim_version() -> str:
    return __version__


def _try_lock(fd: int) -> bool:
    """Exclusive, non-blocking lock on the open file ``fd``; False if another process holds one."""
    if fcntl is None:  # pragma: no cover
        return True
    try:
        if hasattr(fcntl, "F_OFD_SETLK"):
            # struct flock {short l_type, l_whence; off_t l_start, l_len; pid_t l_pid} (l_pid 0 for OFD)
            fcntl.fcntl(fd, fcntl.F_OFD_SETLK, struct.pack("hhqqi4x", fcntl.F_WRLCK, os.SEEK_SET, 0, 0, 0))
        else:  # pragma: no cover - macOS / BSD
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as exc:
        if exc.errno in (errno.EACCES, errno.EAGAIN):
            return False
        raise
    return True


def _same_file(fd: int, path: Path) -> bool:
    try:
        a, b = os.fstat(fd), os.stat(path)
    except OSError:
        return False
    return (a.st_dev, a.st_ino) == (b.st_dev, b.st_ino)


# -- one case as a row -------------------------------------------------------------------------
def _row_from_result(case: Case, result: CaseResult) -> dict:
    return {"key": case.key, "index": int(case.index), "kind": case.kind, "status": result.status,
            "params_json": case.params_json(), "error": result.error, "traceback": result.traceback,
            "previous_error": "", "attempts": 1, "elapsed_s": float(result.elapsed_s), "worker": result.worker,
            "finished_utc": _utc_now(), "attempt_id": uuid.uuid4().hex,
            "metrics": {k: float(v) for k, v in result.metrics.items()},
            "units": {k: result.units.get(k, "unspecified") for k in result.metrics},
            "series": {k: np.ascontiguousarray(v, dtype=np.float64) for k, v in result.series.items()},
            "series_units": {k: result.series_units.get(k, "unspecified") for k in result.series}}


def checksum(row: dict) -> str:
    """SHA-256 of a row's fields, metrics and series (what :func:`read_results` verifies)."""
    scalars = {k: row[k] for k in _STR_COLUMNS + _INT_COLUMNS + _FLOAT_COLUMNS if k != "checksum"}
    scalars["index"], scalars["attempts"] = int(scalars["index"]), int(scalars["attempts"])
    scalars["elapsed_s"] = float(scalars["elapsed_s"])
    h = hashlib.sha256(json.dumps([scalars, sorted(row["metrics"].items())], sort_keys=True).encode())
    for name in sorted(row["series"]):
        values = np.ascontiguousarray(row["series"][name], dtype="<f8")
        h.update(json.dumps([name, list(values.shape)]).encode())
        h.update(values.tobytes())
    return h.hexdigest()


def _encode_record(row: dict) -> bytes:
    head = {k: v for k, v in row.items() if k != "series"}
    head["series"] = [[k, list(np.shape(v))] for k, v in row["series"].items()]
    text = json.dumps(head).encode()
    blob = b"".join(np.ascontiguousarray(v, dtype="<f8").tobytes() for v in row["series"].values())
    payload = struct.pack("<I", len(text)) + text + blob
    return _FRAME.pack(_MAGIC, len(payload), zlib.crc32(payload)) + payload


def _decode_records(data: bytes):
    """Rows of a journal segment; stops at a torn or damaged record. Returns (rows, problem)."""
    rows, pos = [], 0
    while pos < len(data):
        if len(data) - pos < _FRAME.size:
            return rows, "torn"
        magic, length, crc = _FRAME.unpack_from(data, pos)
        payload = data[pos + _FRAME.size:pos + _FRAME.size + length]
        if magic != _MAGIC:
            return rows, f"bad record at byte {pos}"
        if len(payload) < length:
            return rows, "torn"
        if zlib.crc32(payload) != crc:
            return rows, f"record at byte {pos} fails its CRC"
        try:
            (n,) = struct.unpack_from("<I", payload)
            row = json.loads(payload[4:4 + n])
            blob, series = payload[4 + n:], {}
            for name, shape in row["series"]:
                count = int(np.prod(shape)) * 8
                series[name] = np.frombuffer(blob[:count], dtype="<f8").reshape(shape).copy()
                blob = blob[count:]
            row["series"] = series
        except (ValueError, KeyError, TypeError, struct.error) as exc:
            return rows, f"record at byte {pos} cannot be decoded ({exc})"
        rows.append(row)
        pos += _FRAME.size + length
    return rows, None


# -- reading a file ----------------------------------------------------------------------------
def _held_elsewhere(path, exc) -> ResultsFileError:
    """The error for HDF5 refusing to open ``path`` because it is open elsewhere with other locking
    settings (an ``h5py.File(path)`` handle, locking on, in this process: a notebook's, say; the store
    opens with locking off, so another program's lock does not stop it): nothing is wrong with the
    file (:func:`vehsim.io.hdf5.lock_problem`)."""
    return ResultsFileError(
        f"results file {str(path)!r} is open elsewhere with HDF5 file locking ({type(exc).__name__}: {exc}); "
        "it was not read and nothing in it is lost: close that handle (an h5py.File(...) of it in this "
        "process, e.g. a notebook's; or open it there with locking=False, as vehsim does), then retry")


def _damaged(path, exc) -> ResultsFileError:
    if lock_problem(exc):
        return _held_elsewhere(path, exc)
    return ResultsFileError(
        f"results file {str(path)!r} is damaged and cannot be read ({type(exc).__name__}: {exc}); move it "
        "away (the cases must be rerun) or restore a backup")


def _read_rows_v2(f) -> list[dict]:
    cases = f.get("cases")
    if cases is None:
        return []
    cols = {}
    for name in _STR_COLUMNS:
        cols[name] = cases[name].asstr()[()] if name in cases else None
    for name in _INT_COLUMNS + _FLOAT_COLUMNS:
        cols[name] = cases[name][()] if name in cases else None
    n = len(cols["key"])
    if any(v is None or len(v) != n for v in cols.values()):
        raise KeyError("a column of /cases is missing or has the wrong length")
    metrics = {name: (ds[()], str(ds.attrs.get("unit", "unspecified"))) for name, ds in f.get("metrics", {}).items()}
    series_cols = {name: (g["data"][()], g["offset"][()], g["shape"][()], str(g.attrs.get("unit", "unspecified")))
                   for name, g in f.get("series", {}).items()}
    rows = []
    for i in range(n):
        row = {k: (str(v[i]) if k in _STR_COLUMNS else v[i]) for k, v in cols.items()}
        row["index"], row["attempts"], row["elapsed_s"] = int(row["index"]), int(row["attempts"]), float(row["elapsed_s"])
        row["metrics"] = {m: float(values[i]) for m, (values, _) in metrics.items() if not np.isnan(values[i])}
        row["units"] = {m: metrics[m][1] for m in row["metrics"]}
        row["series"], row["series_units"] = {}, {}
        for name, (data, offset, shape, unit) in series_cols.items():
            if offset[i] >= 0:
                rows_, ncol = int(shape[i][0]), int(shape[i][1])
                values = data[int(offset[i]):int(offset[i]) + rows_ * ncol]
                row["series"][name] = values if ncol == 1 else values.reshape(rows_, ncol)
                row["series_units"][name] = unit
        rows.append(row)
    return rows


def _row_from_v1_group(key: str, g) -> dict:
    metrics = {n: float(ds[()]) for n, ds in g["metrics"].items()}
    row = {"key": key, "index": int(g.attrs["index"]), "kind": str(g.attrs["kind"]), "status": str(g.attrs["status"]),
           "params_json": str(g.attrs["params_json"]), "error": str(g.attrs.get("error", "")),
           "traceback": str(g.attrs.get("traceback", "")), "previous_error": str(g.attrs.get("previous_error", "")),
           "attempts": int(g.attrs.get("attempts", 1)), "elapsed_s": float(g.attrs.get("elapsed_s", 0.0)),
           "worker": str(g.attrs.get("worker", "")), "finished_utc": str(g.attrs.get("finished_utc", "")),
           "attempt_id": str(g.attrs.get("attempt_id", "")), "metrics": metrics,
           "units": {n: str(ds.attrs.get("unit", "unspecified")) for n, ds in g["metrics"].items()},
           "series": {}, "series_units": {}}
    for name, ds in g.get("series", {}).items():
        row["series"][name] = np.asarray(ds[()], dtype=np.float64)
        row["series_units"][name] = str(ds.attrs.get("unit", "unspecified"))
    return row


def _read_rows(path) -> tuple[dict, list[dict]]:
    """(root attributes, rows) of a results file of either format version; clear errors."""
    path = Path(path)
    try:
        with h5py.File(path, "r", locking=False) as f:
            attrs = dict(f.attrs)
            if attrs.get("format") != FORMAT:
                raise ResultsFileError(f"{str(path)!r} is not a vehsim sweep results file "
                                       f"(format={attrs.get('format')!r}); choose another file")
            version = int(attrs.get("format_version", 1))
            if version == 1:
                rows = [_row_from_v1_group(k, g) for k, g in f.get("cases", {}).items()]
            elif version == 2:
                rows = _read_rows_v2(f)
            else:
                raise ResultsFileError(f"{str(path)!r} has results format version {version}, newer than this "
                                       f"vehsim reads ({FORMAT_VERSION}); upgrade vehsim")
    except StoreError:
        raise
    except (OSError, KeyError, TypeError, ValueError, UnicodeDecodeError, IndexError) as exc:
        raise _damaged(path, exc) from None
    return attrs, rows


def _check_format(path) -> None:
    try:
        with h5py.File(path, "r", locking=False) as f:
            fmt = f.attrs.get("format")
    except (OSError, KeyError, TypeError, ValueError) as exc:
        if lock_problem(exc):
            raise _held_elsewhere(path, exc) from None
        raise ResultsFileError(f"{str(path)!r} is not a readable HDF5 file ({exc}); choose another --out") from None
    if fmt != FORMAT:
        raise ResultsFileError(f"{str(path)!r} is not a vehsim sweep results file (format={fmt!r}); "
                               "choose another --out file")


def _describe(row) -> str:
    return f"case {row['index'] + 1} (key {row['key']}, {row['params_json']})"


@dataclass
class StoredCase:
    """One case as read back from a results file."""

    key: str
    index: int
    kind: str
    status: str
    params: dict
    metrics: dict = field(default_factory=dict)
    units: dict = field(default_factory=dict)
    error: str = ""
    attempts: int = 1
    elapsed_s: float = 0.0
    series: dict = field(default_factory=dict)
    previous_error: str = ""
    traceback: str = ""
    worker: str = ""


class SweepStore:
    """Crash-safe, resumable writer of a sweep's results file (scheme in the module docstring).

    Parameters
    ----------
    path : str or Path
        The results file, e.g. ``results.h5`` (a symlink is followed: the file it points to is
        written and locked).
    flush_interval_s : float
        Minimum time between commits of finished cases into the file [s]; 0 commits every case.
        The interval stretches to ten times the last commit's duration.
    append : bool
        Allow a spec with another ``[sweep] name`` than the one the file holds (its cases are
        added to the file); otherwise :meth:`set_spec` refuses, naming both.

    Examples
    --------
    >>> with SweepStore("results.h5") as store:      # doctest: +SKIP
    ...     store.set_spec(spec)
    ...     for case in spec.cases:
    ...         if store.status().get(case.key) != "done":
    ...             store.add(case, run_case(case))
    """

    def __init__(self, path, flush_interval_s: float = 2.0, append: bool = False):
        self.given_path = Path(path)
        self.path = Path(os.path.realpath(path))
        self.journal = self.path.with_name(self.path.name + ".journal")
        self.flush_interval_s = float(flush_interval_s)
        self.append = bool(append)
        self.warnings: list[str] = []
        self._lock_fd = None
        self._spec: SweepSpec | None = None
        self._spec_dirty = False
        self._last_commit = time.monotonic()
        self._last_commit_cost = 0.0
        self._rows: dict[str, dict] = {}        # committed: key -> small info (status, attempts, ...)
        self._pending: dict[str, dict] = {}     # journalled, not yet committed: key -> full row
        self._segment_fd = None
        self._segment = None
        self._old_segments: list[Path] = []
        self._attrs: dict = {}
        self._created = False

    # -- life cycle ------------------------------------------------------------------------------
    def __enter__(self):
        self.open()
        return self

    def __exit__(self, *exc):
        self.close()

    def _error(self, action: str, exc: OSError) -> StoreError:
        done = sum(r["status"] == "done" for r in self._rows.values())
        return StoreError(
            f"cannot {action} {str(self.given_path)!r}: {exc.strerror or exc}; the file holds the {done} case(s) "
            f"of the last commit and nothing else was lost; free space or make {str(self.path.parent)!r} "
            "writable, then run the same command to resume")

    def open(self) -> "SweepStore":
        """Lock the file, clean up after a crashed run, verify the stored cases, merge its journal."""
        if self.given_path.name in ("", ".", "..") or self.path.is_dir():
            raise ResultsFileError(f"results path {str(self.given_path)!r} is a folder; give a file name such as "
                                   f"{str(self.given_path / 'results.h5')!r}")
        if self.path.exists() and not self.path.is_file():
            raise ResultsFileError(f"results path {str(self.given_path)!r} exists and is not a file")
        if self.path.exists():
            _check_format(self.path)                 # refuses a file that is not ours before touching anything
        if not self.path.parent.is_dir():
            try:
                self.path.parent.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise self._error("create the folder of", exc) from None
        if not os.access(self.path.parent, os.W_OK | os.X_OK):
            raise StoreError(f"cannot write in {str(self.path.parent)!r} (permission denied); choose another --out "
                             "or make the folder writable")
        try:
            self._take_lock()
        except OSError as exc:
            raise self._error("create", exc) from None
        try:
            attrs, rows = _read_rows(self.path)
        except BaseException:
            self._release()
            raise
        self._attrs = attrs
        if self._spec is not None:
            try:
                self._check_spec()
            except BaseException:
                self._release()
                raise
        bad = []
        for position, row in enumerate(rows):
            if "checksum" in row and row["checksum"] != checksum(row):
                bad.append((position, row))
                continue
            self._rows[row["key"]] = {k: row[k] for k in ("index", "status", "attempts", "error",
                                                          "previous_error", "attempt_id")}
            self._rows[row["key"]]["row"] = position
        if bad:
            names = "; ".join(_describe(r) for _, r in bad[:5]) + (f"; and {len(bad) - 5} more" if len(bad) > 5 else "")
            self.warnings.append(f"{len(bad)} stored case(s) of {str(self.given_path)!r} fail their checksum "
                                 f"(damaged) and are rerun: {names}")
            for position, row in bad:     # rewritten in place as failed: consistent again, and rerun
                try:
                    json.loads(row["params_json"])
                    params_json = row["params_json"]
                except ValueError:
                    params_json = "{}"
                error = "the stored result failed its checksum (the file was damaged); rerun to recompute it"
                self._rows[row["key"]] = {"index": row["index"], "status": "failed", "attempts": row["attempts"],
                                          "error": error, "previous_error": "", "attempt_id": "", "row": position}
                self._pending[row["key"]] = {
                    **{k: row[k] for k in _STR_COLUMNS + _INT_COLUMNS + _FLOAT_COLUMNS}, "_keep": True,
                    "status": "failed", "params_json": params_json, "error": error, "traceback": "",
                    "previous_error": "", "attempt_id": uuid.uuid4().hex, "finished_utc": _utc_now(),
                    "metrics": {}, "units": {}, "series": {}, "series_units": {}}
        try:
            for stale in self.path.parent.glob(f".{self.path.name}.tmp-*"):
                stale.unlink()
            self._recover_journal()
        except OSError as exc:
            self._release()
            raise self._error("clean up after the last run of", exc) from None
        upgrade = int(attrs.get("format_version", FORMAT_VERSION)) == 1
        if upgrade:      # format 1 -> 2: rewrite every row in the new layout, in one replacement
            for row in rows:
                self._pending.setdefault(row["key"], {**row, "_keep": True})
            self._rows = {}
        try:
            self.commit(force=upgrade)
        except BaseException:
            self._release()
            raise
        return self

    def _take_lock(self) -> None:
        for _ in range(50):
            try:
                fd = os.open(self.path, os.O_RDWR)
            except FileNotFoundError:
                if self._create_empty():
                    continue
                continue
            if not _try_lock(fd):
                os.close(fd)
                raise StoreLockedError(
                    f"another sweep is writing {str(self.given_path)!r} (it holds the file's lock); wait for it to "
                    "finish or write to another --out file")
            if _same_file(fd, self.path):   # not replaced between open and lock
                self._lock_fd = fd
                return
            os.close(fd)
        raise StoreLockedError(f"{str(self.given_path)!r} keeps being replaced by another process; "
                               "is another sweep writing it?")

    def _create_empty(self) -> bool:
        tmp = self.path.with_name(f".{self.path.name}.tmp-{os.getpid()}-{uuid.uuid4().hex[:8]}")
        try:
            with h5py.File(tmp, "w", locking=False) as f:
                f.attrs["format"] = FORMAT
                f.attrs["format_version"] = FORMAT_VERSION
                f.attrs["created_utc"] = _utc_now()
            try:
                os.link(tmp, self.path)    # fails if another process created it meanwhile
            except FileExistsError:
                return False
            except OSError:                # a file system without hard links
                if self.path.exists():
                    return False
                os.replace(tmp, self.path)
            self._created = True
            return True
        finally:
            tmp.unlink(missing_ok=True)

    def discard_if_unused(self) -> None:
        """Remove the results file this store created if no case was ever committed to it (a sweep
        that stopped before its first case leaves nothing behind); then release the lock."""
        if self._created and not self._rows and not self._pending and self._lock_fd is not None \
                and _same_file(self._lock_fd, self.path):
            self.path.unlink(missing_ok=True)
            if self._segment_fd is not None:
                os.close(self._segment_fd)
                self._segment_fd = None
                self._segment.unlink(missing_ok=True)
            with contextlib.suppress(OSError):
                self.journal.rmdir()
        self._release()

    def _release(self) -> None:
        if self._segment_fd is not None:
            os.close(self._segment_fd)
            self._segment_fd = None
        if self._lock_fd is not None:
            os.close(self._lock_fd)       # releases the lock
            self._lock_fd = None

    def close(self) -> None:
        """Commit what is pending and release the lock."""
        if self._lock_fd is None:
            return
        try:
            self.commit()
            if self._segment_fd is not None:           # everything is committed: no journal left
                os.close(self._segment_fd)
                self._segment_fd = None
                self._segment.unlink(missing_ok=True)
                with contextlib.suppress(OSError):
                    self.journal.rmdir()
        finally:
            self._release()

    def _recover_journal(self) -> None:
        if not self.journal.is_dir():
            return
        for stale in self.journal.glob(".*.tmp"):
            stale.unlink()
        for entry in sorted(self.journal.glob("*.h5")):          # a format-1 journal entry
            try:
                with h5py.File(entry, "r", locking=False) as f:
                    row = _row_from_v1_group(entry.stem, f["case"])
            except (OSError, KeyError, TypeError, ValueError) as exc:
                self.warnings.append(f"journal entry {str(entry)!r} is damaged ({exc}); its case is rerun")
                row = None
            if row is not None and not self._already_merged(row):
                self._pending[row["key"]] = row
            self._old_segments.append(entry)
        for segment in sorted(self.journal.glob("*.log")):
            rows, problem = _decode_records(segment.read_bytes())
            if problem and problem != "torn":
                self.warnings.append(f"journal {str(segment)!r}: {problem}; the cases after it are rerun")
            for row in rows:
                if not self._already_merged(row):
                    self._pending[row["key"]] = row
            self._old_segments.append(segment)

    def _already_merged(self, row) -> bool:
        old = self._rows.get(row["key"])
        return bool(old and row.get("attempt_id") and old["attempt_id"] == row["attempt_id"])

    # -- queries ---------------------------------------------------------------------------------
    def status(self) -> dict[str, str]:
        """``{case key: "done" | "failed"}`` of the committed cases (a damaged case is absent)."""
        return {k: r["status"] for k, r in self._rows.items() if r["status"] != "damaged"}

    def failures(self) -> dict[str, tuple[int, str]]:
        """``{case key: (index, error)}`` of the committed failed cases."""
        return {k: (r["index"], r["error"]) for k, r in self._rows.items() if r["status"] == "failed"}

    # -- writing ---------------------------------------------------------------------------------
    def set_spec(self, spec: SweepSpec) -> None:
        """Record the sweep's spec in the file at the next commit (before or after :meth:`open`).

        Raises
        ------
        SpecMismatchError
            The file holds the cases of a sweep with another name and ``append`` is False (given
            before :meth:`open`, the file is refused before anything in it changes).
        """
        self._spec = spec
        if self._lock_fd is not None:
            self._check_spec()

    def _check_spec(self) -> None:
        spec = self._spec
        stored = self._attrs.get("sweep_name")
        if stored and stored != spec.name and not self.append:
            raise SpecMismatchError(
                f"{str(self.given_path)!r} holds the results of sweep {stored!r}, not of this spec's sweep "
                f"{spec.name!r}; add --append to store both in one file, or choose another --out")
        self._spec_dirty = self._attrs.get("spec_toml") != spec.source or stored != spec.name

    def _segment_write(self, data: bytes) -> None:
        if self._segment_fd is None:
            self.journal.mkdir(exist_ok=True)
            self._segment = self.journal / f"{os.getpid()}-{uuid.uuid4().hex[:8]}.log"
            self._segment_fd = os.open(self._segment, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
        start = os.lseek(self._segment_fd, 0, os.SEEK_END)
        try:
            view = memoryview(data)
            while view:
                view = view[os.write(self._segment_fd, view):]
        except OSError:
            try:
                os.ftruncate(self._segment_fd, start)
            except OSError:  # pragma: no cover
                pass
            raise

    def add(self, case: Case, result: CaseResult) -> None:
        """Journal one finished case and commit if the flush interval has passed."""
        self.add_many([(case, result)])

    def add_many(self, pairs) -> None:
        """Journal finished cases (one write) and commit if the flush interval has passed."""
        if self._lock_fd is None:
            raise RuntimeError("SweepStore is not open")
        rows = []
        for case, result in pairs:
            if result.key != case.key:
                raise ValueError(f"result for case {result.key} given for case {case.key}")
            rows.append(_row_from_result(case, result))
        try:
            self._segment_write(b"".join(_encode_record(r) for r in rows))
        except OSError as exc:
            raise self._error("journal a finished case next to", exc) from None
        for row in rows:
            self._pending[row["key"]] = row
        interval = max(self.flush_interval_s, 10.0 * self._last_commit_cost)
        if time.monotonic() - self._last_commit >= interval:
            self.commit()

    def commit(self, force: bool = False) -> int:
        """Merge the pending cases into the results file by atomic replacement; returns cases merged."""
        if self._lock_fd is None:
            raise RuntimeError("SweepStore is not open")
        if not _same_file(self._lock_fd, self.path):
            raise StoreError(f"{str(self.given_path)!r} was deleted or replaced by another program during the "
                             "sweep, so this sweep stopped writing it (cases not yet committed stay in "
                             f"{str(self.journal)!r}); run the same command to resume: it runs what the file lacks")
        if not self._pending and not self._spec_dirty and not force:
            if self._old_segments:
                self._clean_journal()
            self._last_commit = time.monotonic()
            return 0
        start = time.perf_counter()
        tmp = self.path.with_name(f".{self.path.name}.tmp-{os.getpid()}")
        rows = list(self._pending.values())
        try:
            if self._rows:
                shutil.copyfile(self.path, tmp)
                mode = "a"
            else:
                mode = "w"
            with h5py.File(tmp, mode, locking=False) as f:
                merged = self._write_rows(f, rows)
            fd = os.open(tmp, os.O_RDWR)
            try:
                os.fsync(fd)
                if not _try_lock(fd):  # pragma: no cover - nobody else knows this file
                    raise OSError(errno.EAGAIN, "cannot lock the new results file")
                os.replace(tmp, self.path)
            except BaseException:
                os.close(fd)
                raise
            _fsync_dir(self.path.parent)
        except OSError as exc:
            tmp.unlink(missing_ok=True)
            raise self._error("update", exc) from None
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
        os.close(self._lock_fd)
        self._lock_fd = fd
        self._rows.update(merged)
        self._pending.clear()
        self._spec_dirty = False
        self._clean_journal()
        self._last_commit = time.monotonic()
        self._last_commit_cost = time.perf_counter() - start
        return len(rows)

    def _clean_journal(self) -> None:
        try:
            if self._segment_fd is not None:
                os.ftruncate(self._segment_fd, 0)
            for entry in self._old_segments:
                entry.unlink(missing_ok=True)
            self._old_segments = []
            if self._segment_fd is None and self.journal.is_dir() and not any(self.journal.iterdir()):
                self.journal.rmdir()
        except OSError as exc:  # the file is committed; a left-over journal is merged idempotently
            self.warnings.append(f"could not clean the journal {str(self.journal)!r}: {exc}")

    def _write_rows(self, f, rows) -> dict:
        """Write ``rows`` into the open file (append new keys, replace known ones); returns row info."""
        if "format" not in f.attrs:          # a new file, or format 1 rewritten: keep what the old one said
            f.attrs["format"] = FORMAT
            f.attrs["created_utc"] = self._attrs.get("created_utc", _utc_now())
            for key in ("sweep_name", "kind", "spec_toml", "specs_json"):
                if key in self._attrs:
                    f.attrs[key] = self._attrs[key]
            if "sweep_name" in self._attrs and "specs_json" not in self._attrs:
                f.attrs["specs_json"] = json.dumps([str(self._attrs["sweep_name"])])
        f.attrs["format_version"] = FORMAT_VERSION
        cases = f.require_group("cases")
        n_old = len(cases["key"]) if "key" in cases else 0
        for name in _STR_COLUMNS + _INT_COLUMNS + _FLOAT_COLUMNS:
            if name not in cases:
                dtype = h5py.string_dtype() if name in _STR_COLUMNS else (np.int64 if name in _INT_COLUMNS else np.float64)
                cases.create_dataset(name, shape=(0,), maxshape=(None,), chunks=(_CHUNK,), dtype=dtype)
        # where each row goes: its old row (a rerun of a failed / damaged case) or a new one
        position, info, n_new = {}, {}, n_old
        for row in rows:
            old = self._rows.get(row["key"])
            if row.pop("_keep", False):
                pass                                 # upgraded from format 1: attempts as stored
            elif old is not None:
                row["attempts"] = int(old["attempts"]) + 1
                row["previous_error"] = old["error"] or old["previous_error"]
            if old is not None and "row" in old:
                position[row["key"]] = old["row"]
            else:
                position[row["key"]] = n_new
                n_new += 1
            row["checksum"] = checksum(row)
        order = sorted(rows, key=lambda r: position[r["key"]])
        rows_at = np.array([position[r["key"]] for r in order], dtype=np.int64)

        replaced = int(np.sum(rows_at < n_old))      # sorted by position: the replaced rows come first

        def put(ds, values):
            if ds.shape[0] < n_new:
                ds.resize((n_new,) + ds.shape[1:])
            values = np.array(values, dtype=object) if ds.dtype.kind == "O" else np.asarray(values, dtype=ds.dtype)
            for i in range(replaced):
                ds[int(rows_at[i])] = values[i]
            if replaced < len(order):
                ds[n_old:n_new] = values[replaced:]          # the new rows: one contiguous slice

        for name in _STR_COLUMNS + _INT_COLUMNS + _FLOAT_COLUMNS:
            put(cases[name], [r[name] for r in order])
        metrics = f.require_group("metrics")
        names = sorted({m for r in order for m in r["metrics"]} | set(metrics))
        for name in names:
            if name not in metrics:
                ds = metrics.create_dataset(name, shape=(n_old,), maxshape=(None,), chunks=(_CHUNK,),
                                            dtype=np.float64, fillvalue=np.nan)
                unit = next(r["units"].get(name) for r in order if name in r["metrics"])
                ds.attrs["unit"] = unit or "unspecified"
            put(metrics[name], [r["metrics"].get(name, np.nan) for r in order])
        series_names = sorted({s for r in order for s in r["series"]} | set(f.get("series", {})))
        if series_names:
            sgroup = f.require_group("series")
            for name in series_names:
                if name not in sgroup:
                    g = sgroup.create_group(name)
                    g.create_dataset("data", shape=(0,), maxshape=(None,), chunks=(65536,), dtype=np.float64)
                    g.create_dataset("offset", shape=(n_old,), maxshape=(None,), chunks=(_CHUNK,), dtype=np.int64,
                                     fillvalue=-1)
                    g.create_dataset("shape", shape=(n_old, 2), maxshape=(None, 2), chunks=(_CHUNK, 2),
                                     dtype=np.int64)
                    g.attrs["unit"] = next(r["series_units"].get(name) for r in order if name in r["series"])
                g = sgroup[name]
                data = g["data"]
                start = data.shape[0]
                offsets, shapes, chunks = [], [], []
                for r in order:
                    v = r["series"].get(name)
                    if v is None:
                        offsets.append(-1)
                        shapes.append((0, 0))
                        continue
                    v = np.asarray(v, dtype=np.float64)
                    v2 = v.reshape(len(v), -1) if v.ndim else v.reshape(1, 1)
                    offsets.append(start)
                    shapes.append(v2.shape)
                    chunks.append(v2.ravel())
                    start += v2.size
                if chunks:
                    flat = np.concatenate(chunks)
                    data.resize((start,))
                    data[start - flat.size:start] = flat
                put(g["offset"], offsets)
                put(g["shape"], shapes)
        if self._spec is not None:
            previous = json.loads(f.attrs.get("specs_json", "[]"))
            if self._spec.name not in previous:
                previous.append(self._spec.name)
            f.attrs["specs_json"] = json.dumps(previous)
            f.attrs["sweep_name"] = self._spec.name
            stored_kind = f.attrs.get("kind")
            f.attrs["kind"] = self._spec.kind if stored_kind in (None, self._spec.kind) else "mixed"
            f.attrs["spec_toml"] = self._spec.source
        f.attrs["vehsim_version"] = _vehsim_version()
        f.attrs["updated_utc"] = _utc_now()
        status = cases["status"].asstr()[()]
        f.attrs["n_cases"] = len(status)
        f.attrs["n_done"] = int(np.sum(status == "done"))
        f.attrs["n_failed"] = int(np.sum(status == "failed"))
        for r in order:
            info[r["key"]] = {"row": position[r["key"]], "index": r["index"], "status": r["status"],
                              "attempts": r["attempts"], "error": r["error"], "previous_error": r["previous_error"],
                              "attempt_id": r["attempt_id"]}
        return info


def _stored(row) -> StoredCase:
    return StoredCase(key=row["key"], index=row["index"], kind=row["kind"], status=row["status"],
                      params=json.loads(row["params_json"]), metrics=row["metrics"], units=row["units"],
                      error=row["error"], attempts=row["attempts"], elapsed_s=row["elapsed_s"],
                      series=row["series"], previous_error=row["previous_error"], traceback=row["traceback"],
                      worker=row["worker"])


def read_results(path, series: bool = False) -> list[StoredCase]:
    """Read every committed case of a results file, in spec order (``index``).

    Every case's checksum is verified (format version 2), which reads its series too; with
    ``series=False`` they are not returned.

    Parameters
    ----------
    path : str or Path
    series : bool
        Also load the recorded time series.

    Returns
    -------
    list of StoredCase

    Raises
    ------
    ResultsFileError
        The file is not a results file, cannot be read, or a case fails its checksum (naming it).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"results file {str(path)!r} not found")
    _, rows = _read_rows(path)
    out = []
    for row in rows:
        if "checksum" in row and row["checksum"] != checksum(row):
            raise ResultsFileError(f"{_describe(row)} in {str(path)!r} fails its checksum: the stored values are "
                                   "damaged; re-run the sweep command on this file to recompute it")
        if not series:
            row["series"] = {}
        out.append(_stored(row))
    out.sort(key=lambda c: (c.index, c.key))
    return out
