"""Checkpoints: the complete state of a run in one HDF5 file, for a bitwise continuation.

``RUN_DIR/checkpoint.h5`` holds (format version ``FORMAT_VERSION``):

- attributes: ``vesph_checkpoint_format`` (int), ``vesph_version``, ``case_toml`` (the resolved
  case text), ``step``, ``t`` (s), ``n_neighbour_builds``, ``loop_s`` (wall-clock seconds of the
  time loop so far, for history's wall_s column), ``threads``, ``written`` (ISO time),
  ``precision`` ("float64" or "float32": the float type of the run, numerics.precision resolved;
  files without it are float64);
- datasets (all of that float type, stored as they are in memory so that a float32 run resumes
  bit for bit; fluid particles first as in :class:`vesph.simulation.Simulation`):
  ``x``, ``v`` (n_fluid, 3), ``rho`` (n_fluid,), ``tau`` (n_fluid, 6), the rates ``dv`` (n_fluid, 3),
  ``drho`` (n_rows,), ``dtau`` (n_fluid, 6), ``x_ref`` (n_fluid, 3) (the positions the Verlet list
  was last built from) and ``p`` (N,) (for a snapshot or diagnostics right after a restore).

Wall particles never move and their p, tau and L (and, for the fang2006 wall or
numerics.wall_velocity = "mirror", v) are re-derived from the fluid at every rate evaluation, so
the fluid arrays above are the whole state; the one exception, numerics.wall_polymer_stress =
"constitutive", adds the wall-on tau and its rate (``tau_wall``, ``dtau_wall``, (n_rows - n_fluid,
6), OPTIONAL_DATASETS), and surface tension on the improved wall with numerics.wall_dry_pressure =
"gas" the wall-on particles' wetted shares of the last rate evaluation, which the next step's
particle shift reads (``wet``, (n_rows - n_fluid,); a file of such a run written before the shift
read them lacks it and resumes with the shares of the run's initial state in its first step's
shift, which then differs slightly; every later step takes those of its own rate evaluation),
and any run with surface tension the surface layer's followed curvature (``kbar``, (n_fluid,),
physics.followed_curvature, numerics.curvature_memory; a file written before it lacks it, and
its run, whose case.toml has no curvature_memory key, resumes with 0, which does not read it). A file is written to
``.checkpoint.h5.tmp``, flushed, fsync'ed and moved over ``checkpoint.h5`` with :func:`os.replace`:
``checkpoint.h5`` is always the last complete checkpoint, whatever moment a run is killed at.
"""

from __future__ import annotations

import datetime as _dt
import io
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .output import _atomic_write

FORMAT_VERSION = 1
CHECKPOINT_FILE = "checkpoint.h5"

# dataset -> shape in terms of (n_fluid, n_rows, n_total)
_SHAPES = {
    "x": lambda nf, nr, n: (nf, 3),
    "v": lambda nf, nr, n: (nf, 3),
    "rho": lambda nf, nr, n: (nf,),
    "tau": lambda nf, nr, n: (nf, 6),
    "dv": lambda nf, nr, n: (nf, 3),
    "drho": lambda nf, nr, n: (nr,),
    "dtau": lambda nf, nr, n: (nf, 6),
    "x_ref": lambda nf, nr, n: (nf, 3),
    "p": lambda nf, nr, n: (n,),
}
DATASETS = tuple(_SHAPES)
# written only by runs that have them: the wall-on polymer stress and its rate of
# numerics.wall_polymer_stress = "constitutive", (n_rows - n_fluid, 6)
OPTIONAL_DATASETS = ("tau_wall", "dtau_wall", "wet", "kbar")
# their shapes in terms of (n_fluid, n_rows)
_OPTIONAL_SHAPES = {"tau_wall": lambda nf, nr: (nr - nf, 6),
                    "dtau_wall": lambda nf, nr: (nr - nf, 6),
                    "wet": lambda nf, nr: (nr - nf,),
                    "kbar": lambda nf, nr: (nf,)}
PRECISIONS = {"float64": np.dtype(np.float64), "float32": np.dtype(np.float32)}
_ATTRS = ("vesph_checkpoint_format", "vesph_version", "case_toml", "step", "t",
          "n_neighbour_builds", "loop_s")


class CheckpointError(RuntimeError):
    """A checkpoint that cannot be used; ``str(e)`` is one line naming the file and what is wrong."""


@dataclass
class Checkpoint:
    """A checkpoint read back: its case text, counters and arrays."""

    path: Path
    case_toml: str
    step: int
    t: float
    n_neighbour_builds: int
    loop_s: float
    vesph_version: str
    threads: int | None
    precision: str = "float64"
    arrays: dict = field(default_factory=dict)

    def state(self) -> dict:
        """The dict :meth:`vesph.simulation.Simulation.restore_state` takes."""
        return {**self.arrays, "step": self.step, "t": self.t,
                "n_neighbour_builds": self.n_neighbour_builds}


def _vesph_version() -> str:
    from . import __version__

    return __version__


def write_checkpoint(path: str | os.PathLike, state: dict, case_toml: str, *, loop_s: float = 0.0,
                     threads: int | None = None) -> Path:
    """Write ``state`` (from ``Simulation.checkpoint_state()``) to ``path`` atomically.

    Raises :class:`vesph.output.OutputError` (one line) if the file cannot be written; the
    previous checkpoint, if any, is then left as it was.
    """
    import h5py

    path = Path(path)
    # The HDF5 image is built in memory and written with plain file calls: h5py's own writes do
    # not fail cleanly on a full disk (measured: an error at deallocation, then a segfault).
    dtype = np.dtype(state["x"].dtype)
    if dtype not in PRECISIONS.values():
        raise ValueError(f"write_checkpoint: state arrays of {dtype}, not float32 or float64")
    image = io.BytesIO()
    with h5py.File(image, "w") as f:
        f.attrs["vesph_checkpoint_format"] = FORMAT_VERSION
        f.attrs["vesph_version"] = _vesph_version()
        f.attrs["case_toml"] = case_toml
        f.attrs["step"] = int(state["step"])
        f.attrs["t"] = float(state["t"])
        f.attrs["n_neighbour_builds"] = int(state["n_neighbour_builds"])
        f.attrs["loop_s"] = float(loop_s)
        f.attrs["threads"] = -1 if threads is None else int(threads)
        f.attrs["written"] = _dt.datetime.now().isoformat(timespec="seconds")
        f.attrs["precision"] = dtype.name
        for name in DATASETS + tuple(n for n in OPTIONAL_DATASETS if n in state):
            f.create_dataset(name, data=np.ascontiguousarray(state[name], dtype))
    _atomic_write(path, image.getvalue())
    return path


def read_checkpoint(path: str | os.PathLike) -> Checkpoint:
    """Read and check a checkpoint; raises :class:`CheckpointError` with a one-line message.

    Checked: the file exists and is HDF5, it is a vesph checkpoint of format FORMAT_VERSION,
    every attribute and dataset is present, and the datasets' shapes agree with each other.
    :func:`check_against` then checks them against a Simulation of the case.
    """
    import h5py

    path = Path(path)
    where = f"checkpoint '{path}'"
    if not path.exists():
        raise CheckpointError(f"{where}: no such file; the run was stopped before its first "
                              "checkpoint: start it again with vesph run ... --force")
    try:
        is_hdf5 = h5py.is_hdf5(path)
    except OSError as exc:
        raise CheckpointError(f"{where}: cannot read: {exc}") from None
    if not is_hdf5:
        raise CheckpointError(f"{where}: not an HDF5 file (corrupt or foreign); "
                              "a vesph checkpoint is written by vesph run")
    try:
        with h5py.File(path, "r") as f:
            attrs = dict(f.attrs)
            if "vesph_checkpoint_format" not in attrs:
                raise CheckpointError(f"{where}: an HDF5 file but not a vesph checkpoint "
                                      "(no 'vesph_checkpoint_format' attribute)")
            fmt = attrs["vesph_checkpoint_format"]
            if not isinstance(fmt, (int, np.integer)) or int(fmt) != FORMAT_VERSION:
                raise CheckpointError(
                    f"{where}: checkpoint format {_text(fmt)} (written by vesph "
                    f"{_text(attrs.get('vesph_version', '?'))}); this vesph {_vesph_version()} "
                    f"reads format {FORMAT_VERSION} only: resume with that version or start again")
            missing = [a for a in _ATTRS if a not in attrs]
            if missing:
                raise CheckpointError(f"{where}: missing attributes {', '.join(missing)} "
                                      "(truncated or not written by vesph)")
            missing = [d for d in DATASETS if d not in f]
            if missing:
                raise CheckpointError(f"{where}: missing datasets {', '.join(missing)}; "
                                      f"a checkpoint holds {', '.join(DATASETS)}")
            precision = _text(attrs.get("precision", "float64"))
            if precision not in PRECISIONS:
                raise CheckpointError(f"{where}: precision attribute {precision!r} is not one of "
                                      f"{', '.join(PRECISIONS)}")
            arrays = {}
            for name in DATASETS + tuple(n for n in OPTIONAL_DATASETS if n in f):
                ds = f[name]
                if not isinstance(ds, h5py.Dataset) or ds.dtype != PRECISIONS[precision]:
                    raise CheckpointError(f"{where}: dataset '{name}' is not {precision} "
                                          f"(got {getattr(ds, 'dtype', type(ds).__name__)})")
                arrays[name] = ds[()]
    except CheckpointError:
        raise
    except Exception as exc:   # truncated or damaged HDF5: h5py raises OSError / KeyError / ...
        raise CheckpointError(f"{where}: unreadable ({_one_line(exc)}); the file is truncated "
                              "or damaged") from None
    # n_fluid: the length most fluid datasets agree on, so that the odd one out is named
    lengths = [arrays[d].shape[0] if arrays[d].ndim else -1
               for d in ("x", "v", "rho", "tau", "dv", "dtau", "x_ref")]
    nf = max(set(lengths), key=lengths.count)
    nr = arrays["drho"].shape[0] if arrays["drho"].ndim == 1 else -1
    n = arrays["p"].shape[0] if arrays["p"].ndim == 1 else -1
    _check_shapes(where, arrays, nf, nr, n)
    for name in OPTIONAL_DATASETS:
        want = _OPTIONAL_SHAPES[name](nf, nr)
        if name in arrays and arrays[name].shape != want:
            raise CheckpointError(f"{where}: dataset '{name}' has shape {arrays[name].shape}, "
                                  f"expected {want} (n_fluid = {nf}, n_rows = {nr})")
    step = int(attrs["step"])
    if step < 0:
        raise CheckpointError(f"{where}: step = {step} must be >= 0")
    threads = int(attrs.get("threads", -1))
    return Checkpoint(path=path, case_toml=_text(attrs["case_toml"]), step=step,
                      t=float(attrs["t"]), n_neighbour_builds=int(attrs["n_neighbour_builds"]),
                      loop_s=float(attrs["loop_s"]), vesph_version=_text(attrs["vesph_version"]),
                      threads=None if threads < 0 else threads, precision=precision,
                      arrays=arrays)


def _check_shapes(where, arrays, nf, nr, n) -> None:
    for name, shape in _SHAPES.items():
        want = shape(nf, nr, n)
        if arrays[name].shape != want or min(want) < 0:
            raise CheckpointError(f"{where}: dataset '{name}' has shape {arrays[name].shape}, "
                                  f"expected {want} (n_fluid = {nf}, n_rows = {nr}, N = {n})")


def check_against(ckpt: Checkpoint, sim) -> None:
    """Raise CheckpointError unless the checkpoint's shapes fit the Simulation ``sim`` of its case."""
    where = f"checkpoint '{ckpt.path}'"
    want = np.dtype(sim.dtype).name
    if ckpt.precision != want:
        raise CheckpointError(f"{where}: written by a {ckpt.precision} run but its case runs in "
                              f"{want} (numerics.precision = {sim.case.numerics.precision!r}, "
                              f"device {sim.case.numerics.device!r}): not this run's checkpoint")
    nf, nr, n = sim.n_fluid, sim.n_rows, sim.x.shape[0]
    for name, shape in _SHAPES.items():
        want = shape(nf, nr, n)
        if ckpt.arrays[name].shape != want:
            raise CheckpointError(
                f"{where}: dataset '{name}' has shape {ckpt.arrays[name].shape} but its case has "
                f"{want} (n_fluid = {nf}, n_rows = {nr}, N = {n}): not this run's checkpoint")
    wall_tau = sim.wall_tau
    if "wet" in ckpt.arrays and not sim.wl.wet.shape[0]:
        raise CheckpointError(
            f"{where}: has dataset 'wet' (the wall's wetted shares) but its case does not wet the "
            f"wall (numerics.wall_dry_pressure = {sim.case.numerics.wall_dry_pressure!r}, "
            f"fluid.surface_tension = {sim.case.fluid.surface_tension!r}): not this run's "
            "checkpoint")
    if ("kbar" not in ckpt.arrays and sim.sf.kbar.shape[0]
            and sim.case.numerics.curvature_memory > 0):
        raise CheckpointError(
            f"{where}: lacks dataset 'kbar' (the followed curvature) but its case follows the "
            f"curvature (numerics.curvature_memory = {sim.case.numerics.curvature_memory!r}): "
            "not this run's checkpoint")
    if "kbar" in ckpt.arrays and not sim.sf.kbar.shape[0]:
        raise CheckpointError(
            f"{where}: has dataset 'kbar' (the followed curvature of surface tension) but its "
            f"case has none (fluid.surface_tension = {sim.case.fluid.surface_tension!r}): not this "
            "run's checkpoint")
    for name in ("tau_wall", "dtau_wall"):
        if (name in ckpt.arrays) != wall_tau:
            raise CheckpointError(
                f"{where}: {'has' if name in ckpt.arrays else 'lacks'} dataset '{name}' but its "
                f"case {'does not integrate' if not wall_tau else 'integrates'} the wall-on polymer "
                f"stress (numerics.wall_polymer_stress = "
                f"{sim.case.numerics.wall_polymer_stress!r}): not this run's checkpoint")
    if abs(ckpt.t - ckpt.step * sim.dt) > 1e-9 * max(1.0, abs(ckpt.t)):
        raise CheckpointError(f"{where}: t = {ckpt.t!r} s is not step * dt = {ckpt.step} * "
                              f"{sim.dt!r} s")


def _text(value) -> str:
    if isinstance(value, bytes):
        return value.decode("utf-8", "replace")
    return str(value)


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__
