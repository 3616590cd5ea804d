"""The flow store: one Zarr (v3) layout for every flow source, opened with xarray.

Layout (see docs/architecture.md):

- ``velocity``: float32, dims ``(time, component, z, y, x)``, one chunk per frame so that a
  frame is one read; ``component`` runs over x, y, z velocity components.
- coordinates ``time`` (simulation time units), ``x``, ``y``, ``z`` (node positions ``i*dx``).
- global attributes: ``turbnav_store_version``, ``box_size``, ``grid_spacing``, ``grid_n``,
  ``frame_interval``, ``viscosity``, ``source``, ``provenance`` (JSON), ``flow_card`` (JSON,
  stores made by :func:`turbnav.flowstage.make_dns_flow` only), ``units`` and
  ``frame_crc32`` (list: CRC-32 of each frame's float32 little-endian C-order bytes, recorded
  at write time).

Integrity (see :func:`check_chunk_files`, :func:`verify_flow_store`): the fill value is NaN,
so a chunk that is missing reads as non-finite data, never as plausible numbers; every open
checks that every chunk file is present (and, uncompressed, of the exact size), and a full
verification reads every frame, checks it is finite and compares it with ``frame_crc32``.
A user store is never written to: its card lives in ``results/flow/<name>/``.

Frames are stored uncompressed: lossless codecs gain only 1.1-1.3x on turbulent float32
velocity (NOTES.md) and decompression would cost every swimmer run a second read pass.

Writes are atomic: everything goes to ``<path>.tmp-<pid>`` and is renamed onto ``<path>``
only once complete, so a killed job never leaves a store that looks finished.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import shutil
import threading
import time as _time
import zlib
from collections import OrderedDict
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

import numpy as np

from .fields import (
    Flow,
    InterleavedWindows,
    check_layout,
    frame_window,
    grid_bundle,
    grid_eval,
    interleaved_bundle,
)
from .interp import TIME_SNAP, interleave_frames, interleaved_shape

import warnings

# Snakemake drops a .snakemake_timestamp file into directory() outputs; zarr warns about
# the foreign object on every open. It is harmless.
warnings.filterwarnings("ignore", message=r"Object at \.snakemake_timestamp", category=UserWarning)

STORE_VERSION = 1
SIM_LENGTH_UNIT = "box length unit (box = 2*pi for the DNS)"
SIM_TIME_UNIT = "simulation time unit"


class FlowStoreError(ValueError):
    """A flow store is missing, incomplete, corrupt, or not in the turbnav layout."""


class NonFiniteDataError(ValueError):
    """A result would contain non-finite values where only finite ones are meaningful."""


def frame_crc32(frame: np.ndarray) -> int:
    """CRC-32 of a frame as stored: float32, little-endian, C order."""
    a = np.ascontiguousarray(frame, dtype="<f4")
    return zlib.crc32(memoryview(a).cast("B"))


def remove_stale_temporaries(path, any_pid: bool = False) -> list[str]:
    """Remove the temporaries a killed writer of ``path`` left behind; returns their paths.

    Covers ``<name>.tmp-<pid>`` / ``<name>.old-<pid>`` (:func:`atomic_path`),
    ``.<name>.tmp-<pid>`` (CSV tables, figures) and, with ``any_pid``, ``.<name>.*.tmp``
    (``tempfile`` names of the JSON card writer). Temporaries of a live process other than
    this one are kept unless ``any_pid`` (Snakemake never runs two jobs for one output, so at
    the start of a job every temporary of its outputs is stale).
    """
    final = Path(path)
    removed = []
    if not final.parent.is_dir():
        return removed
    name = final.name
    for q in final.parent.iterdir():
        qn = q.name
        stem = qn[1:] if qn.startswith(".") else qn
        if not stem.startswith(name + "."):
            continue
        rest = stem[len(name) + 1 :]
        tag, _, pid = rest.rpartition("-")
        if tag in ("tmp", "old") and pid.isdigit():
            if not any_pid and int(pid) != os.getpid() and _pid_alive(int(pid)):
                continue
        elif not (any_pid and qn.startswith(".") and rest.endswith(".tmp")):
            continue
        _remove(q)
        removed.append(str(q))
    return removed


def clean_stale_outputs(paths, log=print) -> list[str]:
    """:func:`remove_stale_temporaries` with ``any_pid`` for every output of a job (call at
    the start of a Snakemake script)."""
    removed = [r for p in paths for r in remove_stale_temporaries(p, any_pid=True)]
    if removed and log:
        log(f"[cleanup] removed stale temporaries: {removed}")
    return removed


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


@contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary sibling path; on success rename it onto ``path``.

    Works for files and directories. On an exception the temporary path is removed and the
    original ``path`` (if any) is left untouched.
    """
    final = Path(path)
    final.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(final)
    tmp = final.with_name(f"{final.name}.tmp-{os.getpid()}")
    _remove(tmp)
    try:
        yield tmp
    except BaseException:
        _remove(tmp)
        raise
    if final.exists():
        # os.replace cannot replace a non-empty directory: move the old one aside first.
        old = final.with_name(f"{final.name}.old-{os.getpid()}")
        _remove(old)
        os.replace(final, old)
        os.replace(tmp, final)
        _remove(old)
    else:
        os.replace(tmp, final)


def _remove(p: Path) -> None:
    if p.is_dir() and not p.is_symlink():
        shutil.rmtree(p)
    elif p.exists() or p.is_symlink():
        p.unlink()


class FlowStoreWriter:
    """Write a velocity series frame by frame into a new flow store (atomically).

    Use as a context manager; the store appears at ``path`` only when the block exits
    without error, with every frame written and uniform frame times::

        with FlowStoreWriter(path, n=64, box_size=2*np.pi, viscosity=0.012, source="dns",
                             provenance={...}) as w:
            for i, (t, frame) in enumerate(series):
                w.write_frame(i, t, frame)
            w.set_attrs(flow_card=card)

    ``n_frames`` may be given up front (the array is then allocated once) or left ``None``
    when the count is known only while generating (the array grows).
    """

    def __init__(
        self,
        path,
        *,
        n: int,
        box_size: float,
        viscosity: float,
        source: str,
        provenance: dict,
        n_frames: int | None = None,
    ):
        if n < 4 or not box_size > 0 or (n_frames is not None and n_frames < 2):
            raise FlowStoreError(
                f"invalid store geometry: n={n} (>= 4), box_size={box_size} "
                f"(> 0), n_frames={n_frames} (>= 2 or None)"
            )
        self.path = Path(path)
        self.n, self.box_size = int(n), float(box_size)
        self.n_frames = n_frames
        self._attrs = {
            "turbnav_store_version": STORE_VERSION,
            "box_size": self.box_size,
            "grid_n": self.n,
            "grid_spacing": self.box_size / self.n,
            "viscosity": float(viscosity),
            "source": str(source),
            "provenance": json.dumps(provenance, default=_json_default),
            "units": json.dumps(
                {
                    "length": SIM_LENGTH_UNIT,
                    "time": SIM_TIME_UNIT,
                    "velocity": "length unit / time unit",
                }
            ),
            "Conventions": "CF-1.10",
        }
        self._times: dict[int, float] = {}
        self._crc: dict[int, int] = {}
        self._ctx = None

    def __enter__(self):
        import zarr

        self._ctx = atomic_path(self.path)
        self._tmp = self._ctx.__enter__()
        g = zarr.open_group(str(self._tmp), mode="w", zarr_format=3)
        n = self.n
        self._vel = g.create_array(
            "velocity",
            shape=(self.n_frames or 0, 3, n, n, n),
            chunks=(1, 3, n, n, n),
            dtype="float32",
            dimension_names=["time", "component", "z", "y", "x"],
            compressors=None,
            fill_value=np.nan,
        )
        self._vel.attrs.update(
            {
                "units": "length unit / time unit",
                "long_name": "flow velocity",
                "components": "x,y,z",
            }
        )
        nodes = np.arange(n) * (self.box_size / n)
        for name in ("x", "y", "z"):
            c = g.create_array(
                name, shape=(n,), dtype="float64", dimension_names=[name], compressors=None
            )
            c[:] = nodes
            c.attrs.update({"units": SIM_LENGTH_UNIT, "axis": name.upper()})
        self._group = g
        return self

    def write_frame(self, index: int, time: float, frame: np.ndarray) -> None:
        """Write frame ``index`` at ``time`` (array (3, n, n, n), component-z-y-x order)."""
        frame = np.asarray(frame)
        if frame.shape != (3, self.n, self.n, self.n):
            raise FlowStoreError(
                f"frame {index} has shape {frame.shape}, expected {(3, self.n, self.n, self.n)}"
            )
        if not np.all(np.isfinite(frame)):
            raise FlowStoreError(f"frame {index} (t={time}) contains non-finite values")
        if index >= self._vel.shape[0]:
            if self.n_frames is not None:
                raise FlowStoreError(f"frame index {index} >= n_frames {self.n_frames}")
            self._vel.resize((index + 1,) + self._vel.shape[1:])
        f32 = np.ascontiguousarray(frame, dtype=np.float32)
        self._vel[index] = f32
        self._times[int(index)] = float(time)
        self._crc[int(index)] = frame_crc32(f32)

    def set_attrs(self, **attrs) -> None:
        """Add global attributes (dicts and lists are stored as JSON strings)."""
        for k, v in attrs.items():
            self._attrs[k] = (
                json.dumps(v, default=_json_default) if isinstance(v, (dict, list)) else v
            )

    @property
    def frames(self):
        """The frames written so far, indexable as ``frames[i] -> (3, n, n, n)`` (read back)."""
        return self._vel

    @property
    def times(self) -> np.ndarray:
        """Times of the frames written so far, in index order."""
        return np.array([self._times[i] for i in sorted(self._times)])

    def _finish(self) -> None:
        nt = self._vel.shape[0]
        missing = [i for i in range(nt) if i not in self._times]
        if nt < 2 or missing:
            raise FlowStoreError(
                f"store {self.path}: {nt} frames, never written: {missing[:10]}; "
                "refusing to finish the store"
            )
        times = np.array([self._times[i] for i in range(nt)])
        dt = np.diff(times)
        if not np.allclose(dt, dt.mean(), rtol=1e-9, atol=0) or dt.mean() <= 0:
            raise FlowStoreError(f"store {self.path}: frame times are not uniform and increasing")
        t = self._group.create_array(
            "time", shape=(nt,), dtype="float64", dimension_names=["time"], compressors=None
        )
        t[:] = times
        t.attrs.update({"units": SIM_TIME_UNIT, "standard_name": "time"})
        self._attrs["frame_interval"] = float(dt.mean())
        self._attrs["frame_crc32"] = [self._crc[i] for i in range(nt)]
        self._group.attrs.update(self._attrs)
        self._group.attrs["complete"] = True

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            try:
                self._finish()
            except BaseException as e:
                self._ctx.__exit__(type(e), e, e.__traceback__)
                raise
        return self._ctx.__exit__(exc_type, exc, tb)


def update_store_attrs(path, **attrs) -> None:
    """Add or replace global attributes of an existing store (JSON-encodes dicts/lists)."""
    import zarr

    g = zarr.open_group(str(path), mode="r+")
    g.attrs.update(
        {
            k: (json.dumps(v, default=_json_default) if isinstance(v, (dict, list)) else v)
            for k, v in attrs.items()
        }
    )


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


_REQUIRED_ATTRS = (
    "turbnav_store_version",
    "box_size",
    "grid_n",
    "frame_interval",
    "viscosity",
    "source",
)


def open_flow_store(path, check_files: bool = True):
    """Open a flow store with xarray and check its layout. Returns an ``xarray.Dataset``.

    Raises :class:`FlowStoreError` with a message saying what is wrong (missing path,
    unfinished write, missing variable or attribute, wrong dims, non-uniform frame times,
    and with ``check_files`` a missing or truncated chunk file, naming file and frame). The
    file check only stats files (about a millisecond per hundred frames); the data check is
    :func:`verify_flow_store`.
    """
    import xarray as xr

    p = Path(path)
    if not p.exists():
        raise FlowStoreError(f"flow store {p} does not exist")
    try:
        ds = xr.open_zarr(str(p), chunks=None, consolidated=False)
    except Exception as e:  # zarr raises a zoo of errors for foreign directories
        raise FlowStoreError(f"{p} is not a readable Zarr store: {e}") from e
    problems = []
    if "velocity" not in ds:
        problems.append("no variable 'velocity'")
    elif ds["velocity"].dims != ("time", "component", "z", "y", "x"):
        problems.append(
            f"velocity dims are {ds['velocity'].dims}, expected "
            "('time', 'component', 'z', 'y', 'x')"
        )
    else:
        shape = ds["velocity"].shape
        if shape[1] != 3 or not (shape[2] == shape[3] == shape[4]):
            problems.append(f"velocity shape {shape}: need 3 components on a cubic grid")
    missing = [a for a in _REQUIRED_ATTRS if a not in ds.attrs]
    if missing:
        problems.append(f"missing attributes {missing}")
    if not ds.attrs.get("complete", False):
        problems.append("store is not marked complete (an interrupted or foreign write)")
    if not problems:
        if ds.attrs["turbnav_store_version"] > STORE_VERSION:
            problems.append(
                f"store version {ds.attrs['turbnav_store_version']} is newer than "
                f"this turbnav understands ({STORE_VERSION})"
            )
        t = np.asarray(ds["time"].values)
        dt = float(ds.attrs["frame_interval"])
        if t.size < 2 or not np.allclose(np.diff(t), dt, rtol=1e-6, atol=0):
            problems.append(f"frame times are not uniform with spacing frame_interval = {dt}")
        crc = ds.attrs.get("frame_crc32")
        if crc is not None and len(crc) != ds["velocity"].shape[0]:
            problems.append(
                f"frame_crc32 has {len(crc)} entries for {ds['velocity'].shape[0]} frames"
            )
    if problems:
        raise FlowStoreError(f"flow store {p} is not a valid turbnav store: " + "; ".join(problems))
    if check_files:
        check_chunk_files(p, times=np.asarray(ds["time"].values))
    return ds


def _velocity_array(p: Path):
    import zarr

    try:
        return zarr.open_array(str(p / "velocity"), mode="r")
    except Exception as e:
        raise FlowStoreError(f"flow store {p}: cannot open the velocity array: {e}") from e


def _frames_of_chunk(arr, coords) -> range:
    step = (arr.shards or arr.chunks)[0]
    return range(coords[0] * step, min(arr.shape[0], (coords[0] + 1) * step))


def check_chunk_files(path, times=None) -> int:
    """Check that every chunk (or shard) file of ``velocity`` exists and, for an
    uncompressed unsharded array, has exactly the size of its decoded data.

    Zarr silently fills a missing chunk with the fill value, and a truncated chunk fails deep
    inside a reshape; this check names the file and the frame instead. Returns the number of
    chunk files checked. Costs one ``stat`` per chunk.
    """
    import itertools
    import math as _m

    p = Path(path)
    arr = _velocity_array(p)
    grid_chunks = arr.shards or arr.chunks
    grid = tuple(_m.ceil(s / c) for s, c in zip(arr.shape, grid_chunks))
    plain = arr.shards is None and not arr.compressors and not arr.filters
    exact = int(np.prod(arr.chunks)) * arr.dtype.itemsize
    nchecked = 0
    for coords in itertools.product(*(range(g) for g in grid)):
        key = arr.metadata.encode_chunk_key(coords)
        f = p / "velocity" / key
        frames = _frames_of_chunk(arr, coords)
        what = _frame_text(frames, times)
        try:
            size = f.stat().st_size
        except FileNotFoundError:
            raise FlowStoreError(
                f"flow store {p}: chunk file {f} of {what} is missing (the "
                "store is incomplete; zarr would read it as fill value "
                f"{arr.fill_value})"
            ) from None
        # the last chunk along time is full-size too in zarr's regular grid
        if plain and size != exact:
            raise FlowStoreError(
                f"flow store {p}: chunk file {f} of {what} has {size} bytes, "
                f"expected {exact} (truncated or overwritten)"
            )
        nchecked += 1
    return nchecked


def _frame_text(frames: range, times) -> str:
    j0, j1 = frames.start, frames.stop - 1
    tt = ""
    if times is not None and len(times) > j1:
        tt = (
            f" (t = {float(times[j0]):.6g})"
            if j0 == j1
            else f" (t = {float(times[j0]):.6g}..{float(times[j1]):.6g})"
        )
    return (f"frame {j0}" if j0 == j1 else f"frames {j0}-{j1}") + tt


def _bad_index_text(frame: np.ndarray) -> str:
    bad = ~np.isfinite(frame)
    idx = np.unravel_index(int(np.argmax(bad)), frame.shape)
    return (
        f"{int(bad.sum())} of {frame.size} values non-finite, the first at "
        f"(component, z, y, x) = {tuple(int(i) for i in idx)}"
    )


class VerifiedFrames:
    """``frames[j]`` of a store's velocity, each checked on read: the read succeeds (a
    truncated or unreadable chunk names its file and frame), the values are finite, and the
    CRC-32 matches ``frame_crc32`` when the store has one. Reads every frame exactly once
    when used by :func:`turbnav.flowcard.compute_flow_card`; ``checked`` counts the frames."""

    def __init__(self, path, times=None, crcs=None):
        self.path = Path(path)
        self._arr = _velocity_array(self.path)
        self.times = times
        self.crcs = crcs
        self.checked = 0
        self.shape = self._arr.shape

    def __len__(self) -> int:
        return self._arr.shape[0]

    def __getitem__(self, j: int) -> np.ndarray:
        j = int(j)
        what = _frame_text(range(j, j + 1), self.times)
        try:
            frame = np.asarray(self._arr[j])
        except Exception as e:
            key = self._arr.metadata.encode_chunk_key(
                (j // (self._arr.shards or self._arr.chunks)[0], 0, 0, 0, 0)
            )
            raise FlowStoreError(
                f"flow store {self.path}: {what} cannot be read from chunk "
                f"file {self.path / 'velocity' / key}: {e}"
            ) from e
        if not np.all(np.isfinite(frame)):
            raise FlowStoreError(
                f"flow store {self.path}: {what} is not finite: {_bad_index_text(frame)}"
            )
        if self.crcs is not None:
            c = frame_crc32(frame)
            if c != int(self.crcs[j]):
                raise FlowStoreError(
                    f"flow store {self.path}: {what} does not match the "
                    f"checksum recorded at write time (crc32 {c:#010x}, "
                    f"recorded {int(self.crcs[j]):#010x}): the data changed "
                    "after the store was written"
                )
        self.checked += 1
        return frame


def verify_flow_store(path, progress=None) -> dict:
    """Full integrity check of a flow store: layout, chunk files, and every frame finite and
    matching its recorded checksum (when the store has ``frame_crc32``).

    Raises :class:`FlowStoreError` naming the file and frame. Returns
    ``{"frames": n, "checksums": bool, "seconds": wall time}``. Reads every frame once.
    """
    t0 = _time.perf_counter()
    ds = open_flow_store(path)
    frames = VerifiedFrames(
        path, times=np.asarray(ds["time"].values), crcs=ds.attrs.get("frame_crc32")
    )
    for j in range(len(frames)):
        frames[j]
        if progress is not None and (j % 100 == 0 or j == len(frames) - 1):
            progress(f"[store] verified frame {j + 1}/{len(frames)}")
    return {
        "frames": frames.checked,
        "checksums": frames.crcs is not None,
        "seconds": _time.perf_counter() - t0,
    }


_FP_IGNORE = (".snakemake_timestamp",)


def file_stamps(root, ignore=()) -> tuple:
    """``(relative path, size, mtime_ns, inode)`` of every file under ``root`` (names in
    ``ignore`` left out), each directory's files in name order before its subdirectories:
    what changes when a file is rewritten in place, added or removed. The stat pass behind
    the store fingerprint and the in-process caches of store checks and shared frames."""
    root = os.fspath(root).rstrip(os.sep) or os.sep
    skip = len(root) + 1
    out = []
    for top, dirs, names in os.walk(root):
        dirs.sort()
        # os.walk joins below root, so the relative path is a slice (relpath is 10x dearer)
        prefix = top[skip:].replace(os.sep, "/") + "/" if len(top) > len(root) else ""
        for name in sorted(names):
            if name in ignore:
                continue
            st = os.stat(os.path.join(top, name))
            out.append((prefix + name, st.st_size, st.st_mtime_ns, st.st_ino))
    return tuple(out)


def store_fingerprint(path, cache=None) -> dict:
    """Content fingerprint of a store directory: every file's relative path, size and CRC-32,
    hashed into ``digest`` (SHA-256 hex, 16 characters).

    Changes when any frame or attribute file is rewritten with different bytes, or a file is
    added, removed or truncated; not when the store is copied unchanged. ``cache`` (a JSON
    file path) keeps each file's CRC keyed by (size, mtime_ns, inode), so repeated calls on
    an unchanged store only stat its files. Returns ``{"digest", "files", "bytes"}``;
    ``{"digest": "missing"}`` when ``path`` does not exist.
    """
    p = Path(path)
    if not p.exists():
        return {"digest": "missing", "files": 0, "bytes": 0}
    old = {}
    if cache is not None and Path(cache).exists():
        try:
            old = json.loads(Path(cache).read_text())
            if old.get("root") != str(p.resolve()):
                old = {}
        except (OSError, ValueError):
            old = {}
    old_files = old.get("files", {})
    files = {}
    h = hashlib.sha256()
    total = 0
    for rel, size, mtime_ns, ino in file_stamps(p, ignore=_FP_IGNORE):
        stamp = [size, mtime_ns, ino]
        prev = old_files.get(rel)
        if prev is not None and prev[:3] == stamp:
            crc = prev[3]
        else:
            with open(p / rel, "rb") as fh:
                crc = zlib.crc32(fh.read())
        files[rel] = stamp + [crc]
        total += size
        h.update(f"{rel}\0{size}\0{crc}\n".encode())
    if cache is not None:
        try:
            Path(cache).parent.mkdir(parents=True, exist_ok=True)
            tmp = Path(f"{cache}.tmp-{os.getpid()}")
            tmp.write_text(json.dumps({"root": str(p.resolve()), "files": files}))
            os.replace(tmp, cache)
        except OSError:
            pass  # a cache that cannot be written only costs time
    return {"digest": h.hexdigest()[:16], "files": len(files), "bytes": total}


def read_flow_card(ds_or_path) -> dict:
    """The flow card stored in a store's attributes (FlowStoreError if absent)."""
    ds = open_flow_store(ds_or_path) if not hasattr(ds_or_path, "attrs") else ds_or_path
    if "flow_card" not in ds.attrs:
        raise FlowStoreError("store has no flow_card attribute; run the flow-card step")
    return json.loads(ds.attrs["flow_card"])


class StoreFlow(Flow):
    """A flow read from a store, streaming frames (a small window in memory).

    A :class:`turbnav.fields.Flow` (``evaluate``, ``kernel_args``, ``t_range``,
    ``box_size``). Memory holds one block of consecutive frames per layout in use
    (``block_bytes`` each, at least one window; windows are views into it: the interleaved
    block for kernels, the planar read block only for ``evaluate`` and planar windows) plus a
    small LRU cache of single frames (``max_cached_frames``), so it does not grow with the
    flow duration; unless opened with ``share_frames``, which trades that bound for one
    process-wide copy of the whole converted store (:func:`shared_frames`).
    """

    _range_name = "the stored flow time range (simulation units)"

    def __init__(self, path_or_ds, max_cached_frames: int = 4, share_frames: bool = False):
        """``share_frames``: take interleaved windows from one process-wide array of the
        whole store's converted frames (:func:`shared_frames`), built by the first flow of
        the process that asks for it and a view for every later one: what in-process
        workflow jobs do, where each job would otherwise read and convert every frame again.
        Falls back to streaming when the converted store exceeds
        :data:`SHARED_FRAMES_BYTES` or the store has no path on disk."""
        self.ds = path_or_ds if hasattr(path_or_ds, "attrs") else open_flow_store(path_or_ds)
        self.share_frames = bool(share_frames)
        self._vel = self.ds["velocity"]
        self.times = np.asarray(self.ds["time"].values, dtype=np.float64)
        self.t_first = float(self.times[0])
        self.dt_frame = float(self.ds.attrs["frame_interval"])
        self._L = float(self.ds.attrs["box_size"])
        self.n = int(self._vel.shape[-1])
        self.inv_dx = self.n / self._L
        self._cache: OrderedDict[int, np.ndarray] = OrderedDict()
        self._max_cached = max(2, int(max_cached_frames))
        self.frames_read = 0

    @property
    def box_size(self) -> float:
        return self._L

    @property
    def t_range(self) -> tuple[float, float]:
        return (float(self.times[0]), float(self.times[-1]))

    def _time_tolerance(self) -> float:
        return TIME_SNAP * self.dt_frame

    @property
    def card(self) -> dict:
        return read_flow_card(self.ds)

    #: frames per read block: as many as fit in this many bytes (at least one window)
    block_bytes = 32 * 2**20

    def frame(self, j: int) -> np.ndarray:
        """Frame ``j`` as a float32 (3, n, n, n) array (a view into the current read block,
        or read and kept in a small LRU cache)."""
        j = int(j)
        blk = getattr(self, "_block", None)
        if blk is not None and self._block_j0 <= j < self._block_j0 + blk.shape[0]:
            return blk[j - self._block_j0]
        if j in self._cache:
            self._cache.move_to_end(j)
            return self._cache[j]
        arr = np.empty((3, self.n, self.n, self.n), dtype=np.float32)
        self._read_frames(j, arr[None])
        self._cache[j] = arr
        while len(self._cache) > self._max_cached:
            self._cache.popitem(last=False)
        return arr

    def _read_frames(self, j0: int, out: np.ndarray) -> None:
        """Read frames ``j0 .. j0 + len(out) - 1`` into ``out`` (float32 (k, 3, n, n, n)).

        Raw chunk reads when the store holds plain little-endian float32 chunks of one frame
        each (the layout FlowStoreWriter writes): one ``readinto`` per frame, no decoding and
        no intermediate copy (zarr's read path measured 2.75x slower on the same chunks).
        Any other layout goes through zarr.
        """
        raw = self._raw_chunk_dir()
        for k in range(out.shape[0]):
            j = j0 + k
            if raw is None:
                out[k] = np.asarray(self._vel[j].values, dtype=np.float32)
            else:
                f = raw / str(j) / "0" / "0" / "0" / "0"
                try:
                    with open(f, "rb", buffering=0) as fh:
                        got = fh.readinto(memoryview(out[k]).cast("B"))
                        extra = fh.read(1)
                except FileNotFoundError:
                    raise FlowStoreError(
                        f"flow store: frame {j}: chunk file {f} is missing "
                        "(never written or deleted)"
                    ) from None
                if got != out[k].nbytes or extra:
                    raise FlowStoreError(
                        f"flow store: chunk file {f} of frame {j} has the "
                        f"wrong size (expected {out[k].nbytes} bytes)"
                    )
            self.frames_read += 1

    def _raw_chunk_dir(self):
        """``<store>/velocity/c`` if its chunks can be read as raw bytes, else None."""
        if hasattr(self, "_raw_dir"):
            return self._raw_dir
        self._raw_dir = None
        enc = getattr(self._vel, "encoding", {}) or {}
        src = enc.get("source") or getattr(self.ds, "encoding", {}).get("source")
        if src and np.little_endian:
            meta_f = Path(src) / "velocity" / "zarr.json"
            try:
                meta = json.loads(meta_f.read_text())
            except (OSError, ValueError):
                meta = None
            n = self.n
            if meta is not None and (
                meta.get("zarr_format") == 3
                and meta.get("data_type") == "float32"
                and meta.get("chunk_grid", {}).get("configuration", {}).get("chunk_shape")
                == [1, 3, n, n, n]
                and meta.get("chunk_key_encoding")
                == {"name": "default", "configuration": {"separator": "/"}}
                and meta.get("codecs") == [{"name": "bytes", "configuration": {"endian": "little"}}]
                and meta.get("shape", [None])[0] == self.times.size
            ):
                self._raw_dir = Path(src) / "velocity" / "c"
        return self._raw_dir

    def kernel_args(self, t_start: float, t_end: float, layout: str = "interleaved"):
        """Flow bundle for times in [t_start, t_end]: ``fields.interleaved_bundle`` (default)
        or, with ``layout="planar"``, ``fields.grid_bundle`` of the frames as stored.

        The window is a view (no copy) into a block of consecutive frames: an integrator
        moving forward in time gets its next windows from the same block, and a new block is
        made when a window leaves it (the frames it shares with the old block are copied
        from memory, the rest read from disk, so each frame is read once on a forward pass).
        A new block is a new array: windows handed out earlier stay valid and unchanged.
        Planar: a read block (``block_bytes``). Interleaved: a block of converted frames
        (:class:`turbnav.fields.InterleavedWindows`), each frame read into a scratch buffer
        (or taken from the planar block or cache when there) and converted once.
        """
        check_layout(layout)
        self.check_times(float(t_start), float(t_end))
        j0, j1 = frame_window(t_start, t_end, self.t_first, self.dt_frame, self.times.size)
        if layout == "interleaved" and self.share_frames:
            if getattr(self, "_shared", None) is None:
                self._shared = shared_frames(self)
            if self._shared is not False:
                return interleaved_bundle(
                    self._shared[j0 : j1 + 1],
                    self.t_first + j0 * self.dt_frame,
                    self.dt_frame,
                    self.inv_dx,
                )
        if layout == "interleaved":
            if getattr(self, "_il", None) is None:
                self._il = InterleavedWindows(self.n, self.times.size, self._planar_frame)
                self._il.block_bytes = self.block_bytes
            win = self._il.window(j0, j1)
            return interleaved_bundle(
                win, self.t_first + j0 * self.dt_frame, self.dt_frame, self.inv_dx
            )
        blk = getattr(self, "_block", None)
        if blk is None or not (self._block_j0 <= j0 and j1 < self._block_j0 + blk.shape[0]):
            self._load_block(j0, j1)
            blk = self._block
        b = self._block_j0
        window = blk[j0 - b : j1 - b + 1]
        return grid_bundle(window, self.t_first + j0 * self.dt_frame, self.dt_frame, self.inv_dx)

    def _planar_frame(self, j: int, scratch: np.ndarray) -> np.ndarray:
        """Frame j from the planar block or cache when there, else read into ``scratch``."""
        blk = getattr(self, "_block", None)
        if blk is not None and self._block_j0 <= j < self._block_j0 + blk.shape[0]:
            return blk[j - self._block_j0]
        if j in self._cache:
            return self._cache[j]
        self._read_frames(j, scratch[None])
        return scratch

    def _load_block(self, j0: int, j1: int) -> None:
        frame_bytes = 3 * self.n**3 * 4
        want = max(j1 - j0 + 1, self.block_bytes // frame_bytes)
        size = min(want, self.times.size - j0)
        new = np.empty((size, 3, self.n, self.n, self.n), dtype=np.float32)
        old = getattr(self, "_block", None)
        k = 0
        while k < size:
            j = j0 + k
            if old is not None and self._block_j0 <= j < self._block_j0 + old.shape[0]:
                new[k] = old[j - self._block_j0]
                k += 1
            elif j in self._cache:
                new[k] = self._cache[j]
                k += 1
            else:  # read the run of frames up to the next one available in memory
                e = k + 1
                while (
                    e < size
                    and j0 + e not in self._cache
                    and not (
                        old is not None and self._block_j0 <= j0 + e < self._block_j0 + old.shape[0]
                    )
                ):
                    e += 1
                self._read_frames(j, new[k:e])
                k = e
        self._block = new
        self._block_j0 = j0

    def evaluate(self, t, x, y, z, want_grad: bool = True):
        """u (3, N) and A (3, 3, N) at time(s) ``t`` (scalar or (N,)) and points (x, y, z),
        simulation units (the :class:`turbnav.fields.Flow` contract)."""
        tt = np.asarray(t, dtype=np.float64)
        if tt.size == 0:
            raise ValueError("evaluate: empty time array")
        t_lo, t_hi = float(np.min(tt)), float(np.max(tt))
        if not (math.isfinite(t_lo) and math.isfinite(t_hi)):
            raise ValueError("times must be finite")
        _, frames, t_first, dt_frame, _, _ = self.kernel_args(t_lo, t_hi, layout="planar")
        t_arg = float(tt) if tt.ndim == 0 else tt
        return grid_eval(frames, t_first, dt_frame, self._L, t_arg, x, y, z, want_grad=want_grad)


#: most bytes of converted frames :func:`shared_frames` keeps in a process (all flows
#: together; the default 64^3 flow takes about 0.8 GB)
SHARED_FRAMES_BYTES = 3 * 2**30

_SHARED_LOCK = threading.Lock()
#: (store path, file stamps) -> {"lock": per-store build lock, "frames": array or None}
_SHARED: OrderedDict[tuple, dict] = OrderedDict()


def _frames_key(flow: StoreFlow):
    """(resolved store path, size/mtime/inode of the velocity array's metadata and every
    chunk file), or None for a store without a path on disk. A rewritten store gets a new
    key, so its old frames are never handed out."""
    src = (getattr(flow._vel, "encoding", {}) or {}).get("source") or getattr(
        flow.ds, "encoding", {}
    ).get("source")
    if not src:
        return None
    root = Path(src).resolve()
    try:
        stamps = file_stamps(root / "velocity")
    except OSError:
        return None
    return (str(root), stamps)


def shared_frames(flow: StoreFlow):
    """All frames of ``flow``'s store as one interleaved float32 array
    (``interleaved_shape(n_frames, n)``), shared by every :class:`StoreFlow` of the process
    opened on the same unchanged store; False when it cannot be shared (larger than
    :data:`SHARED_FRAMES_BYTES`, or no store path). Thread-safe: concurrent first callers
    wait for one build. Kernels only read it; the least recently used stores are dropped
    beyond the budget (windows already handed out stay valid, being references)."""
    n_frames = flow.times.size
    nbytes = 4 * int(np.prod(interleaved_shape(n_frames, flow.n)))
    key = _frames_key(flow) if nbytes <= SHARED_FRAMES_BYTES else None
    if key is None:
        return False
    with _SHARED_LOCK:
        for old in [k for k in _SHARED if k[0] == key[0] and k != key]:
            del _SHARED[old]  # the same store rewritten since
        entry = _SHARED.setdefault(key, {"lock": threading.Lock(), "frames": None})
        _SHARED.move_to_end(key)
    with entry["lock"]:
        if entry["frames"] is None:
            frames = np.empty(interleaved_shape(n_frames, flow.n), dtype=np.float32)
            scratch = np.empty((3, flow.n, flow.n, flow.n), dtype=np.float32)
            for j in range(n_frames):
                interleave_frames(flow._planar_frame(j, scratch)[None], out=frames[j : j + 1])
            entry["frames"] = frames
    with _SHARED_LOCK:
        total = 0
        for k in reversed(list(_SHARED)):
            arr = _SHARED[k]["frames"]
            total += 0 if arr is None else arr.nbytes
            if total > SHARED_FRAMES_BYTES and k != key:
                del _SHARED[k]
    return entry["frames"]


#: variables and attributes that must be finite in every dataset written by the workflow
FINITE_VARIABLES = ("chi_z",)
FINITE_ATTRS = ("threshold_chi_z",)


def check_finite_dataset(ds, path="<dataset>") -> None:
    """Raise :class:`NonFiniteDataError` if a variable in :data:`FINITE_VARIABLES` or an
    attribute in :data:`FINITE_ATTRS` holds a non-finite value (naming it, the count and the
    first bad trajectory)."""
    for name in FINITE_VARIABLES:
        if name in ds.variables:
            v = np.asarray(ds[name].values)
            bad = ~np.isfinite(v)
            if bad.any():
                first = np.unravel_index(int(np.argmax(bad)), v.shape)
                raise NonFiniteDataError(
                    f"refusing to write {path}: {name} has {int(bad.sum())} non-finite "
                    f"value(s) of {v.size}, the first at {dict(zip(ds[name].dims, first))}"
                )
    for name in FINITE_ATTRS:
        if name in ds.attrs:
            try:
                ok = np.isfinite(float(ds.attrs[name]))
            except (TypeError, ValueError):
                ok = False
            if not ok:
                raise NonFiniteDataError(
                    f"refusing to write {path}: attribute {name} = {ds.attrs[name]!r} is not finite"
                )


def result_compressors() -> tuple:
    """Codecs of the numeric arrays of a result dataset: Blosc LZ4 after a byte shuffle.
    On trajectories (chaotic float positions and velocities) the shuffle groups the bytes
    that do repeat (signs, exponents), so this both compresses better and writes faster
    than Zarr's default Zstd (``docs/results.md``, "Result writes")."""
    from zarr.codecs import BloscCodec

    from .zarr_direct import BLOSC_CONFIG  # the one definition, shared with the direct writer

    return (BloscCodec(**BLOSC_CONFIG),)


#: largest chunk of a result array (bytes): a run's arrays are read whole, and each chunk
#: is a file and a round trip through zarr's event loop when written
RESULT_CHUNK_BYTES = 32 * 2**20


def result_chunks(shape, itemsize: int) -> tuple:
    """Chunks of a result array: whole along every axis but the first, which is split only
    where the array exceeds :data:`RESULT_CHUNK_BYTES` (Zarr's default grid cut a run's
    5 MB trajectory arrays into 8 chunks, which made the write slower, docs/results.md)."""
    shape = tuple(int(n) for n in shape)
    if not shape:
        return shape
    row = itemsize * math.prod(shape[1:])
    rows = max(1, min(shape[0], RESULT_CHUNK_BYTES // max(row, 1)))
    return (rows, *shape[1:])


def write_dataset_atomic(ds, path) -> None:
    """Write an xarray Dataset as a Zarr v3 store at ``path`` atomically.

    Numeric variables without a codec of their own get :func:`result_compressors` and
    :func:`result_chunks`; the values stored are the dataset's, bit for bit (the codecs
    are lossless). A plain numeric dataset (every result of a run) is written by
    :func:`turbnav.zarr_direct.write_direct`, which makes the same files without Zarr's
    event loop; any other goes through ``Dataset.to_zarr``. Refuses
    (:class:`NonFiniteDataError`, nothing written) a dataset whose ``chi_z`` or
    ``threshold_chi_z`` is not finite: such a result must never look finished."""
    check_finite_dataset(ds, path)
    from .zarr_direct import direct_writable, write_direct

    if direct_writable(ds) is None:
        # the same store, without xarray's per-array round trips through Zarr's event loop
        with atomic_path(path) as tmp:
            write_direct(ds, tmp, result_chunks)
        return
    codecs = result_compressors()
    encoding = {
        name: {
            "compressors": codecs,
            "chunks": var.encoding.get("chunks") or result_chunks(var.shape, var.dtype.itemsize),
        }
        for name, var in ds.variables.items()
        if var.dtype.kind in "biuf" and not {"compressors", "compressor"} & set(var.encoding)
    }
    with atomic_path(path) as tmp:
        ds.to_zarr(str(tmp), mode="w", zarr_format=3, consolidated=False, encoding=encoding)


def open_dataset(path):
    """Open a Zarr store written by :func:`write_dataset_atomic` (lazily, no dask)."""
    import xarray as xr

    p = Path(path)
    if not p.exists():
        raise FlowStoreError(f"dataset {p} does not exist")
    return xr.open_zarr(str(p), chunks=None, consolidated=False)
