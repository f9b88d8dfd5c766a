"""Marker trajectories written as TRC, CSV or C3D (for examples, tests and other tools)."""

from __future__ import annotations

import os

import numpy as np

from facecast.capture.markers import MarkerData, unit_scale


def _field(v: float) -> str:
    return "" if not np.isfinite(v) else f"{v:.6f}"


def trc_text(data: MarkerData, units: str = "mm") -> str:
    """A TRC file (tab-separated, the Motion Analysis / OpenSim layout) of marker data."""
    scale = 1.0 / unit_scale(units)
    n, m = data.n_frames, len(data.names)
    lines = [f"PathFileType\t4\t(X/Y/Z)\t{os.path.basename(data.source) or 'markers.trc'}",
             "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\t"
             "OrigDataStartFrame\tOrigNumFrames",
             f"{data.fps:g}\t{data.fps:g}\t{n}\t{m}\t{units}\t{data.fps:g}\t"
             f"{int(data.frame_numbers[0])}\t{n}",
             "Frame#\tTime\t" + "\t\t\t".join(data.names) + "\t\t",
             "\t\t" + "\t".join(f"{a}{i + 1}" for i in range(m) for a in "XYZ"),
             ""]
    flat = data.positions.reshape(n, -1) * scale
    for k in range(n):
        lines.append(f"{int(data.frame_numbers[k])}\t{k / data.fps:.6f}\t"
                     + "\t".join(_field(v) for v in flat[k]))
    return "\n".join(lines) + "\n"


def csv_text(data: MarkerData, units: str = "mm", delimiter: str = ";",
             missing: str = "NA") -> str:
    """A CSV file: ``# units`` line, then Frame, Time, NAME_x, NAME_y, NAME_z columns."""
    scale = 1.0 / unit_scale(units)
    n = data.n_frames
    head = ["Frame", "Time"] + [f"{name}_{a}" for name in data.names for a in "xyz"]
    lines = [f"# units: {units}", delimiter.join(head)]
    flat = data.positions.reshape(n, -1) * scale
    for k in range(n):
        lines.append(delimiter.join([str(int(data.frame_numbers[k])), f"{k / data.fps:.6f}"]
                                    + [_field(v) or missing for v in flat[k]]))
    return "\n".join(lines) + "\n"


def write_c3d(data: MarkerData, path: str | os.PathLike, units: str = "mm") -> None:
    """A C3D file (written by ezc3d); missing samples get a residual of -1."""
    import ezc3d

    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [float(data.fps)]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = list(data.names)
    c3d.add_parameter("POINT", "UNITS", [units])
    pos = np.transpose(data.positions, (2, 1, 0)) / unit_scale(units)
    points = np.ones((4, len(data.names), data.n_frames))
    seen = np.isfinite(pos).all(axis=0)
    points[:3] = np.where(seen[None], pos, 0.0)
    c3d["data"]["points"] = points
    residuals = np.where(seen, 0.0, -1.0)[None]
    c3d["data"]["meta_points"]["residuals"] = residuals
    c3d["data"]["meta_points"]["camera_masks"] = np.zeros((7, len(data.names), data.n_frames),
                                                          dtype=bool)
    c3d.write(os.fspath(path))
