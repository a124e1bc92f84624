"""Run folder output: resolved case, time history, particle snapshots, metadata.

A run writes a self-describing folder::

    RUN_DIR/
      case.toml                       fully resolved case
      history.csv                     one row per output time (HISTORY_COLUMNS)
      snapshots/snap_000000.vtu ...   particles, VTK XML UnstructuredGrid
      snapshots.pvd                   ParaView collection of the snapshots with their times
      run.json                        metadata (versions, machine, timings, counts, throughput)

Every file survives an interruption at any moment (even ``kill -9``): history rows are
appended, flushed and fsync'ed one by one (a torn last line is dropped on resume and by
:func:`read_history`); all other files are written to a temporary name in the same folder,
fsync'ed and moved into place with :func:`os.replace`, so they are always complete.
"""

from __future__ import annotations

import csv
import errno
import importlib.metadata
import json
import math
import os
import platform
import socket
import sys
import xml.etree.ElementTree as ET
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

import numpy as np
from pyevtk.hl import pointsToVTK

HISTORY_COLUMNS = (
    "step",
    "t",
    "T",
    "width_x",
    "width_y",
    "width_r",
    "height",
    "n_below_wall",
    "max_speed",
    "kinetic_energy",
    "mass",
    "max_density_error",
    "wall_s",
    # appended by issue 13 (after wall_s, so that readers of the first 13 columns keep working):
    # the lattice's imprint, vesph.isotropy
    "width_continuum",
    "anisotropy",
    "paired_fraction",
    # appended by issue 15: the smallest eigenvalue of the conformation tensor over the fluid
    # (<= 0: direct stress integration has lost positive definiteness); NaN for a Newtonian fluid
    "min_conformation_eigenvalue",
)
# the columns of history.csv before issue 13: a run folder written with them is upgraded on resume
OLD_HISTORY_COLUMNS = HISTORY_COLUMNS[:13]
# every earlier column set (before issue 13, before issue 15): upgraded on resume, NaN padded
EARLIER_HISTORY_COLUMNS = (HISTORY_COLUMNS[:13], HISTORY_COLUMNS[:16])

CASE_FILE = "case.toml"
HISTORY_FILE = "history.csv"
RUN_JSON_FILE = "run.json"
PVD_FILE = "snapshots.pvd"
SNAPSHOT_DIR = "snapshots"

_TENSOR_SUFFIXES = ("xx", "yy", "zz", "xy", "xz", "yz")
# Integer dtypes pyevtk can write as-is; other integer kinds (and bool) become int32.
_VTK_INT_DTYPES = frozenset(
    np.dtype(n) for n in ("int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64")
)


class OutputError(RuntimeError):
    """One-line user-facing message naming the path and the fix."""


def _reason(exc: OSError) -> str:
    """Short human reason and fix for an OSError raised while writing output."""
    if exc.errno == errno.ENOSPC:
        return "disk full; free some space or choose another --out"
    if exc.errno in (errno.EACCES, errno.EPERM):
        return "permission denied; choose a writable --out"
    if exc.errno == errno.EROFS:
        return "read-only file system; choose a writable --out"
    if exc.errno == errno.ENOTDIR:
        return "a parent path is not a folder; choose another --out"
    return f"{exc.strerror or exc}; choose another --out"


@contextmanager
def _guard(path: Path, action: str = "write") -> Iterator[None]:
    """Turn any OSError inside the block into an OutputError naming ``path``."""
    try:
        yield
    except OSError as exc:
        raise OutputError(f"cannot {action} '{path}': {_reason(exc)}") from exc


def _tmp_name(path: Path) -> Path:
    """Temporary sibling used for the atomic replacement of ``path``."""
    return path.with_name(f".{path.name}.tmp")


def _fsync_file(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _discard(path: Path) -> None:
    """Remove ``path`` if present, ignoring errors (cleanup after a failed write)."""
    try:
        path.unlink()
    except OSError:
        pass


def _atomic_write(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` via an fsync'ed temporary file and os.replace."""
    tmp = _tmp_name(path)
    try:
        with _guard(path):
            with open(tmp, "wb") as fh:
                fh.write(data)
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, path)
    except OutputError:
        _discard(tmp)
        raise


def _format_value(name: str, value: Any) -> str:
    """CSV text of one history value: integers exactly, floats with round-trip precision."""
    if isinstance(value, (bool, np.bool_, int, np.integer)):
        return str(int(value))
    try:
        return repr(float(value))
    except (TypeError, ValueError):
        raise ValueError(f"history column {name!r}: expected a number, got {value!r}") from None


def _to_jsonable(obj: Any) -> Any:
    """Recursively convert numpy values, paths and other objects into strict-JSON types.

    Non-finite floats become ``null``; unknown objects become ``str(obj)``.
    """
    if isinstance(obj, Mapping):
        return {str(k): _to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, set, frozenset)):
        return [_to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _to_jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return _to_jsonable(obj.item())
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if obj is None or isinstance(obj, (bool, int, str)):
        return obj
    return str(obj)


def _point_data(fields: Mapping[str, np.ndarray], n: int) -> dict[str, Any]:
    """pyevtk point-data dict from snapshot fields (all but "x").

    (N,) -> scalar, (N,3) -> vector (tuple of 3 contiguous arrays),
    (N,6) -> six scalars ``{name}_xx, _yy, _zz, _xy, _xz, _yz``.
    Floats are written as float64, integers as-is (bool and exotic ints as int32).
    """
    data: dict[str, Any] = {}
    for name, value in fields.items():
        if name == "x":
            continue
        arr = np.asarray(value)
        if arr.dtype.kind in "biu":
            if arr.dtype not in _VTK_INT_DTYPES:
                arr = arr.astype(np.int32)
        elif arr.dtype.kind == "f":
            arr = arr.astype(np.float64, copy=False)
        else:
            raise ValueError(f"snapshot field {name!r}: unsupported dtype {arr.dtype}")
        if arr.shape == (n,):
            data[name] = np.ascontiguousarray(arr)
        elif arr.shape == (n, 3):
            data[name] = tuple(np.ascontiguousarray(arr[:, k]) for k in range(3))
        elif arr.shape == (n, 6):
            for k, suffix in enumerate(_TENSOR_SUFFIXES):
                data[f"{name}_{suffix}"] = np.ascontiguousarray(arr[:, k])
        else:
            raise ValueError(
                f"snapshot field {name!r}: shape {arr.shape}, expected ({n},), ({n}, 3) or ({n}, 6)"
            )
    return data


class RunFolder:
    """Output folder of one run; see the module docstring for its layout.

    ``force`` removes the files a previous run wrote (unrelated files are kept);
    ``resume`` keeps everything, repairs a torn last history line and continues the
    history and the snapshot collection. Use as a context manager or call :meth:`close`.
    """

    def __init__(self, path: str | os.PathLike, *, force: bool = False, resume: bool = False):
        if force and resume:
            raise ValueError("force and resume are mutually exclusive")
        self.path = Path(path)
        self._history: IO[str] | None = None
        self._pvd: dict[str, float] = {}  # relative snapshot file -> time (s)
        with _guard(self.path, "create output folder"):
            if self.path.exists() and not self.path.is_dir():
                raise OutputError(
                    f"output folder '{self.path}' exists and is not a folder; choose another --out"
                )
            self.path.mkdir(parents=True, exist_ok=True)
            if not resume and any(self.path.iterdir()):
                if not force:
                    raise OutputError(
                        f"output folder '{self.path}' exists and is not empty; "
                        "choose another --out or pass --force to overwrite"
                    )
                self._remove_known_contents()
            (self.path / SNAPSHOT_DIR).mkdir(exist_ok=True)
        if resume:
            self._repair_history()
            self._load_pvd()

    # -- setup -------------------------------------------------------------------------

    def _remove_known_contents(self) -> None:
        """Delete what a previous run wrote (and its temporaries); keep everything else."""
        for name in (CASE_FILE, HISTORY_FILE, RUN_JSON_FILE, PVD_FILE):
            p = self.path / name
            p.unlink(missing_ok=True)
            _tmp_name(p).unlink(missing_ok=True)
        snaps = self.path / SNAPSHOT_DIR
        if snaps.is_dir():
            for p in [*snaps.glob("snap_*.vtu"), *snaps.glob(".tmp_snap_*.vtu")]:
                p.unlink()
            if not any(snaps.iterdir()):
                snaps.rmdir()

    def _repair_history(self) -> None:
        """Truncate a torn last line of history.csv and check its header."""
        hist = self.path / HISTORY_FILE
        if not hist.exists():
            return
        with _guard(hist, "repair"):
            with open(hist, "r+b") as fh:
                raw = fh.read()
                if raw and not raw.endswith(b"\n"):
                    fh.truncate(raw.rfind(b"\n") + 1)
                    fh.flush()
                    os.fsync(fh.fileno())
        header = raw.split(b"\n", 1)[0] if b"\n" in raw else b""
        columns = header.decode("utf-8", "replace").strip().split(",")
        if header and any(columns == list(old) for old in EARLIER_HISTORY_COLUMNS):
            # written before the issue-13 or issue-15 columns: add them, NaN (not measured) in
            # the old rows
            pad = ",nan" * (len(HISTORY_COLUMNS) - len(columns))
            lines = raw[: raw.rfind(b"\n") + 1].decode("utf-8").split("\n")[:-1]
            text = ",".join(HISTORY_COLUMNS) + "\n" + "".join(ln + pad + "\n" for ln in lines[1:])
            _atomic_write(hist, text.encode("utf-8"))
        elif header and columns != list(HISTORY_COLUMNS):
            raise OutputError(
                f"cannot resume '{hist}': its columns differ from this version's; "
                "choose another --out or pass --force to overwrite"
            )

    def _load_pvd(self) -> None:
        pvd = self.path / PVD_FILE
        if not pvd.exists():
            return
        try:
            root = ET.parse(pvd).getroot()
            for ds in root.iter("DataSet"):
                self._pvd[ds.attrib["file"]] = float(ds.attrib["timestep"])
        except (OSError, ET.ParseError, KeyError, ValueError) as exc:
            raise OutputError(
                f"cannot resume '{pvd}': unreadable snapshot collection ({exc}); "
                "choose another --out or pass --force to overwrite"
            ) from exc

    def truncate_after(self, step: int) -> None:
        """Forget what was written after ``step`` (resume from a checkpoint at ``step``).

        Drops history rows with a larger step (history.csv rewritten atomically), and the
        snapshots of larger steps: their .vtu files, listed or not, their snapshots.pvd entries
        and stray temporaries. Rows and snapshots up to ``step`` stay, so the continued run adds
        neither duplicates nor gaps.
        """
        if self._history is not None:
            raise RuntimeError("truncate_after must be called before the first append")
        hist = self.path / HISTORY_FILE
        if hist.exists():
            with _guard(hist, "repair"):
                lines = hist.read_text(encoding="utf-8").split("\n")[:-1]
            keep = lines[:1] + [ln for ln in lines[1:] if _row_step(ln) <= step]
            if len(keep) != len(lines):
                _atomic_write(hist, "".join(ln + "\n" for ln in keep).encode("utf-8"))
        snaps = self.path / SNAPSHOT_DIR
        with _guard(snaps, "clean"):
            for p in snaps.glob(".tmp_snap_*"):
                p.unlink()
            for p in snaps.glob("snap_*.vtu"):
                if _snap_step(p.name) > step:
                    p.unlink()
        dropped = [rel for rel in self._pvd if _snap_step(rel) > step]
        for rel in dropped:
            del self._pvd[rel]
        if dropped or (self.path / PVD_FILE).exists():
            self._write_pvd()

    def forget_step(self, step: int, *, row: bool, snapshot: bool) -> None:
        """Drop the history row (``row``) and the snapshot (``snapshot``) of ``step`` if present:
        what a run writes at its last step only, when it is extended beyond it."""
        if self._history is not None:
            raise RuntimeError("forget_step must be called before the first append")
        hist = self.path / HISTORY_FILE
        if row and hist.exists():
            with _guard(hist, "repair"):
                lines = hist.read_text(encoding="utf-8").split("\n")[:-1]
            keep = lines[:1] + [ln for ln in lines[1:] if _row_step(ln) != step]
            if len(keep) != len(lines):
                _atomic_write(hist, "".join(ln + "\n" for ln in keep).encode("utf-8"))
        if snapshot:
            rel = f"{SNAPSHOT_DIR}/snap_{int(step):06d}.vtu"
            if rel in self._pvd:
                del self._pvd[rel]
                self._write_pvd()
            with _guard(self.path / rel, "clean"):
                (self.path / rel).unlink(missing_ok=True)

    # -- writers -----------------------------------------------------------------------

    def write_case(self, toml_text: str) -> None:
        """Write the fully resolved case as case.toml (atomic)."""
        _atomic_write(self.path / CASE_FILE, toml_text.encode("utf-8"))

    def append_history(self, row: Mapping[str, float | int]) -> None:
        """Append one row (keys exactly HISTORY_COLUMNS, SI units) to history.csv, fsync'ed.

        The header is written before the first row of an empty file.
        """
        if set(row) != set(HISTORY_COLUMNS):
            missing = [c for c in HISTORY_COLUMNS if c not in row]
            extra = [k for k in row if k not in HISTORY_COLUMNS]
            raise ValueError(f"history row: missing columns {missing}, unknown columns {extra}")
        line = ",".join(_format_value(c, row[c]) for c in HISTORY_COLUMNS) + "\n"
        hist = self.path / HISTORY_FILE
        with _guard(hist):
            if self._history is None:
                self._history = open(hist, "a", encoding="utf-8", newline="")
                if self._history.tell() == 0:
                    line = ",".join(HISTORY_COLUMNS) + "\n" + line
            self._history.write(line)
            self._history.flush()
            os.fsync(self._history.fileno())

    def write_snapshot(self, step: int, t: float, fields: Mapping[str, np.ndarray]) -> Path:
        """Write particles as snapshots/snap_{step:06d}.vtu and list it in snapshots.pvd.

        ``fields["x"]``: (N,3) positions (m), required. Other fields: (N,) scalars,
        (N,3) vectors or (N,6) symmetric tensors (xx,yy,zz,xy,xz,yz) as point data.
        ``t``: physical time (s). Returns the path of the .vtu file.
        """
        if "x" not in fields:
            raise ValueError("snapshot fields must contain 'x' (N,3 positions)")
        x = np.asarray(fields["x"], dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != 3:
            raise ValueError(f"snapshot field 'x': shape {x.shape}, expected (N, 3)")
        data = _point_data(fields, x.shape[0])
        rel = f"{SNAPSHOT_DIR}/snap_{int(step):06d}.vtu"
        final = self.path / rel
        tmp_base = final.with_name(f".tmp_snap_{int(step):06d}")
        tmp = tmp_base.with_name(tmp_base.name + ".vtu")
        try:
            with _guard(final):
                pointsToVTK(
                    str(tmp_base),
                    *(np.ascontiguousarray(x[:, k]) for k in range(3)),
                    data=data or None,
                )
                _fsync_file(tmp)
                os.replace(tmp, final)
        except OutputError:
            _discard(tmp)
            raise
        self._pvd[rel] = float(t)
        self._write_pvd()
        return final

    def _write_pvd(self) -> None:
        root = ET.Element(
            "VTKFile", type="Collection", version="0.1", byte_order="LittleEndian"
        )
        coll = ET.SubElement(root, "Collection")
        for rel, t in sorted(self._pvd.items(), key=lambda item: (item[1], item[0])):
            ET.SubElement(coll, "DataSet", timestep=repr(t), group="", part="0", file=rel)
        ET.indent(root)
        text = ET.tostring(root, encoding="unicode")
        _atomic_write(self.path / PVD_FILE, ('<?xml version="1.0"?>\n' + text + "\n").encode())

    def write_run_json(self, meta: Mapping) -> None:
        """Write metadata as run.json (atomic, strict JSON; numpy values converted)."""
        text = json.dumps(_to_jsonable(meta), indent=2, allow_nan=False) + "\n"
        _atomic_write(self.path / RUN_JSON_FILE, text.encode("utf-8"))

    # -- lifetime ----------------------------------------------------------------------

    def close(self) -> None:
        """Close the history file (idempotent)."""
        if self._history is not None:
            self._history.close()
            self._history = None

    def __enter__(self) -> RunFolder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _row_step(line: str) -> int:
    """The step (first column) of a history row; a row that is not one counts as after any step."""
    try:
        return int(line.split(",", 1)[0])
    except ValueError:
        return sys.maxsize


def _snap_step(name: str) -> int:
    """The step of a snapshot file name ``.../snap_NNNNNN.vtu`` (-1 if the name is not one)."""
    stem = name.rsplit("/", 1)[-1]
    try:
        return int(stem[len("snap_") : -len(".vtu")])
    except ValueError:
        return -1


def read_history(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Read history.csv (the file or its run folder) into column name -> array.

    Columns holding only integers are int64, others float64. A torn last line
    (no trailing newline, e.g. read during a run) is ignored.
    """
    p = Path(path)
    if p.is_dir():
        p = p / HISTORY_FILE
    with _guard(p, "read"):
        text = p.read_text(encoding="utf-8")
    lines = text.split("\n")[:-1]  # the last element is "" or a torn line
    if not lines:
        return {c: np.empty(0) for c in HISTORY_COLUMNS}
    rows = list(csv.reader(lines))
    header, body = rows[0], rows[1:]
    out: dict[str, np.ndarray] = {}
    for j, name in enumerate(header):
        col = [r[j] for r in body]
        try:
            out[name] = np.array([int(v) for v in col], dtype=np.int64)
        except ValueError:
            out[name] = np.array([float(v) for v in col], dtype=np.float64)
    return out


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as fh:
            for line in fh:
                if line.lower().startswith(("model name", "hardware", "cpu model")):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _version(dist: str) -> str | None:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return None


def git_commit(directory: str | os.PathLike | None = None) -> str | None:
    """``git rev-parse HEAD`` of the checkout holding ``directory`` (default: the vesph package),
    or None when it is not in a git checkout or git is missing (with "+dirty" for local changes)."""
    import subprocess

    where = str(directory or Path(__file__).resolve().parent)
    try:
        head = subprocess.run(["git", "-C", where, "rev-parse", "HEAD"], capture_output=True,
                              text=True, timeout=5)
        if head.returncode != 0:
            return None
        dirty = subprocess.run(["git", "-C", where, "status", "--porcelain", "--untracked-files=no",
                                "--", "."], capture_output=True, text=True, timeout=5)
        return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return None


def machine_info() -> dict:
    """Platform, Python, CPU (count, usable, model), hostname, package versions and numba's
    vector width."""
    try:
        usable = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        usable = os.cpu_count()
    return {
        "platform": platform.platform(),
        "python": sys.version.split()[0],
        "python_implementation": platform.python_implementation(),
        "cpu_count": os.cpu_count(),
        "cpu_usable": usable,
        "cpu_model": _cpu_model(),
        "hostname": socket.gethostname(),
        "versions": {d: _version(d) for d in ("vesph", "numpy", "numba", "pyevtk")},
        "numba_vectors": _numba_vectors(),
    }


def _numba_vectors() -> str:
    """How numba's loops were vectorised: "512-bit" (vesph._wide_vectors on an AVX-512 CPU),
    "forced 4 doubles" (vesph.FORCED_VECTOR_WIDTH on an AVX2 CPU without AVX-512) or "LLVM
    default" (round-off differs between them)."""
    import numba

    from . import FORCED_VECTOR_WIDTH, WIDE_VECTORS_FEATURE

    if FORCED_VECTOR_WIDTH:
        return f"forced {FORCED_VECTOR_WIDTH} doubles"
    return "512-bit" if WIDE_VECTORS_FEATURE in (numba.config.CPU_FEATURES or "") else "LLVM default"
