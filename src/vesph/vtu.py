"""Read back the particle snapshots a run writes: snapshots.pvd and the .vtu files it lists.

pyevtk (see :meth:`vesph.output.RunFolder.write_snapshot`) writes VTK XML UnstructuredGrid files
(raw appended data, one vertex cell per point); :func:`read_vtu` reads them with meshio, a
maintained reader of the format. snapshots.pvd, the ParaView collection that lists them with
their times, is a few lines of XML that :func:`read_pvd` parses itself.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from .output import OutputError

__all__ = ["read_pvd", "read_vtu", "nearest_snapshot"]


def read_pvd(path: str | os.PathLike) -> list[tuple[float, Path]]:
    """(time in s, .vtu path) of each snapshot listed in snapshots.pvd (the file or its run
    folder), sorted by time."""
    p = Path(path)
    if p.is_dir():
        p = p / "snapshots.pvd"
    try:
        root = ET.parse(p).getroot()
        out = [(float(ds.attrib["timestep"]), p.parent / ds.attrib["file"])
               for ds in root.iter("DataSet")]
    except FileNotFoundError:
        raise OutputError(f"'{p}': no such file (a run folder has snapshots.pvd)") from None
    except (OSError, ET.ParseError, KeyError, ValueError) as exc:
        raise OutputError(f"'{p}': unreadable snapshot collection ({exc})") from None
    return sorted(out, key=lambda item: item[0])


def nearest_snapshot(snapshots: list[tuple[float, Path]], t: float) -> tuple[float, Path]:
    """The (time, path) of ``snapshots`` (as from :func:`read_pvd`) nearest to time ``t``."""
    if not snapshots:
        raise OutputError("the run has no snapshots")
    return min(snapshots, key=lambda item: abs(item[0] - t))


def read_vtu(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """The point data of a vesph .vtu snapshot: ``"x"`` (N, 3) positions and every PointData
    array by name ((N,) or (N, components)). Cells (one vertex per point) are skipped."""
    import meshio.vtu      # meshio.read would print and sys.exit(1) on a damaged file

    p = Path(path)
    if not p.is_file():
        raise OutputError(f"'{p}': cannot read: " + ("is a directory" if p.is_dir() else
                                                     "no such file"))
    try:
        mesh = meshio.vtu.read(os.fspath(p))
    except OSError as exc:
        raise OutputError(f"'{p}': cannot read: {exc.strerror or exc}") from None
    except Exception as exc:     # meshio.ReadError, and what a damaged file makes its parser raise
        detail = str(exc) or "no VTK XML UnstructuredGrid in it"
        raise OutputError(f"'{p}': not a vesph snapshot file ({type(exc).__name__}: {detail})") from None
    n = len(mesh.points)
    fields = {"x": np.asarray(mesh.points).reshape(n, 3)}
    for name, data in mesh.point_data.items():
        data = np.asarray(data)
        fields[name] = data.reshape(n) if data.ndim == 2 and data.shape[1] == 1 else data
    return fields
