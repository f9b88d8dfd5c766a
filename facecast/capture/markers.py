"""MarkerData: what every marker reader returns (names, positions in metres, rate, frames)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from facecast.errors import FacecastError, OptionError

#: Metres per unit, by the unit names marker files use.
UNITS: dict[str, float] = {"mm": 1e-3, "cm": 1e-2, "m": 1.0}


def unit_scale(unit: str, where: str = "units") -> float:
    """Metres per unit for a unit name (mm, cm, m; case and a trailing 's' ignored)."""
    key = unit.strip().lower()
    key = {"millimeters": "mm", "millimetres": "mm", "centimeters": "cm", "centimetres": "cm",
           "meters": "m", "metres": "m", "meter": "m", "metre": "m"}.get(key, key)
    if key not in UNITS:
        raise OptionError(where, f"unknown unit; expected {', '.join(UNITS)}", unit)
    return UNITS[key]


@dataclass(frozen=True)
class MarkerData:
    """Marker trajectories: ``positions[frame, marker]`` is xyz in metres (NaN: not seen)."""

    names: tuple[str, ...]
    positions: np.ndarray
    fps: float
    frame_numbers: np.ndarray
    source: str = ""

    def __post_init__(self) -> None:
        shape = self.positions.shape
        if len(shape) != 3 or shape[1] != len(self.names) or shape[2] != 3:
            raise FacecastError(f"{self.source}: marker positions must be (frames, "
                                f"{len(self.names)}, 3), not {shape}")
        if len(self.frame_numbers) != shape[0]:
            raise FacecastError(f"{self.source}: {len(self.frame_numbers)} frame numbers for "
                                f"{shape[0]} frames")
        if not self.fps > 0:
            raise FacecastError(f"{self.source}: the frame rate must be positive, not "
                                f"{self.fps}")

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return int(self.positions.shape[0])

    def index(self, name: str) -> int:
        """Column of a marker by name (KeyError if absent)."""
        return self.names.index(name)
