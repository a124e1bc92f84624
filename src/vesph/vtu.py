"""Read back the particle snapshots a run writes: snapshots.pvd and the .vtu files it lists.

pyevtk (see :meth:`vesph.output.RunFolder.write_snapshot`) writes VTK XML UnstructuredGrid files
with *raw appended* data: an XML header whose DataArray elements carry a byte ``offset`` into the
block after ``<AppendedData encoding="raw">`` and its ``_`` marker; at each offset a size header
(``header_type``, UInt64 here) gives the number of bytes of the array that follows.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from .output import OutputError

__all__ = ["read_pvd", "read_vtu", "nearest_snapshot"]

_VTK_TYPES = {
    "Int8": "i1", "UInt8": "u1", "Int16": "i2", "UInt16": "u2", "Int32": "i4", "UInt32": "u4",
    "Int64": "i8", "UInt64": "u8", "Float32": "f4", "Float64": "f8",
}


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
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise OutputError(f"'{p}': cannot read: {exc.strerror or exc}") from None
    try:
        start = raw.index(b"<AppendedData")
        marker = raw.index(b"_", start) + 1
        root = ET.fromstring(raw[:start] + b"</VTKFile>")
        header = np.dtype(_VTK_TYPES[root.get("header_type", "UInt32")]).newbyteorder("<")
        if root.get("byte_order", "LittleEndian") != "LittleEndian":
            header = header.newbyteorder(">")
        piece = root.find("UnstructuredGrid/Piece")
        n = int(piece.get("NumberOfPoints"))

        def array(elem) -> np.ndarray:
            if elem.get("format") != "appended":
                raise ValueError(f"DataArray {elem.get('Name')!r} is not in appended format")
            off = marker + int(elem.get("offset"))
            size = int(np.frombuffer(raw, dtype=header, count=1, offset=off)[0])
            dtype = np.dtype(_VTK_TYPES[elem.get("type")]).newbyteorder(header.byteorder)
            data = np.frombuffer(raw, dtype=dtype, count=size // dtype.itemsize,
                                 offset=off + header.itemsize)
            comps = int(elem.get("NumberOfComponents", "1"))
            return data.reshape(n, comps) if comps > 1 else data.reshape(n)

        fields = {"x": array(piece.find("Points/DataArray"))}
        point_data = piece.find("PointData")
        if point_data is not None:
            for elem in point_data.iter("DataArray"):
                fields[elem.get("Name")] = array(elem)
    except (ValueError, KeyError, TypeError, AttributeError, ET.ParseError) as exc:
        raise OutputError(f"'{p}': not a vesph snapshot file ({type(exc).__name__}: {exc})") from None
    return fields
