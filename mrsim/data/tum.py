"""TUM trajectory files: ``t tx ty tz qx qy qz qw``, one pose per line, ``#`` comments.

``t`` is in seconds; ``read_tum`` parses it digit by digit into integer nanoseconds so that
a 10-digit epoch with a fractional part loses nothing to float64 rounding. ``write_tum`` writes
9 decimals for time and is atomic (temp file + ``os.replace``), so evo and similar tools never
see a half-written file.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from mrsim.atomic import atomic_write_text
from mrsim.data.types import Trajectory
from mrsim.errors import DatasetError

TUM_HEADER = "# timestamp(s) tx ty tz qx qy qz qw"
_NS_PER_S = 1_000_000_000


def seconds_text_to_ns(text: str) -> int:
    """``"1403636580.83856"`` -> ``1403636580838560000``, exact; exponent forms go via float."""
    whole, dot, frac = text.partition(".")
    if dot and whole.lstrip("+-").isdigit() and frac.isdigit():
        sign = -1 if whole.startswith("-") else 1
        frac_ns = int((frac + "000000000")[:9])
        if len(frac) > 9 and int(frac[9]) >= 5:  # round half up beyond 1 ns
            frac_ns += 1
        return sign * (abs(int(whole)) * _NS_PER_S + frac_ns)
    if not dot and text.lstrip("+-").isdigit():
        return int(text) * _NS_PER_S
    return round(float(text) * _NS_PER_S)


def ns_to_seconds_text(t_ns: int) -> str:
    """Integer nanoseconds -> seconds with exactly 9 decimals, no float rounding."""
    sign = "-" if t_ns < 0 else ""
    whole, frac = divmod(abs(int(t_ns)), _NS_PER_S)
    return f"{sign}{whole}.{frac:09d}"


def read_tum(path: str | os.PathLike) -> Trajectory:
    """Read a TUM trajectory; a malformed line raises ``DatasetError`` naming file and line."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise DatasetError(f"TUM trajectory file {path} does not exist") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise DatasetError(f"cannot read TUM trajectory file {path}: {exc}") from None
    t_ns: list[int] = []
    values: list[list[float]] = []
    for line_no, line in enumerate(text.splitlines(), start=1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        fields = line.replace(",", " ").split()
        if len(fields) != 8:
            raise DatasetError(
                f"{path}, line {line_no}: expected 8 fields 't tx ty tz qx qy qz qw', "
                f"got {len(fields)}"
            )
        try:
            t_ns.append(seconds_text_to_ns(fields[0]))
            values.append([float(f) for f in fields[1:]])
        except ValueError:
            raise DatasetError(f"{path}, line {line_no}: not a number in {line!r}") from None
    if not t_ns:
        raise DatasetError(f"TUM trajectory file {path} holds no poses")
    table = np.asarray(values, dtype=np.float64)
    if not np.all(np.isfinite(table)):
        bad = int(np.flatnonzero(~np.isfinite(table).all(axis=1))[0])
        raise DatasetError(f"{path}: pose {bad + 1} holds a non-finite value")
    return Trajectory(np.asarray(t_ns, dtype=np.int64), table[:, :3], table[:, 3:])


def write_tum(
    path: str | os.PathLike,
    t_s: np.ndarray,
    positions_xyz: np.ndarray,
    quats_xyzw: np.ndarray,
) -> None:
    """Write poses at float times ``t_s`` (seconds) as a TUM file, atomically."""
    t_s = np.asarray(t_s, dtype=np.float64).reshape(-1)
    times = [f"{t:.9f}" for t in t_s]
    _write_rows(path, times, positions_xyz, quats_xyzw)


def write_trajectory_tum(path: str | os.PathLike, trajectory: Trajectory) -> None:
    """Write a :class:`Trajectory` as a TUM file with its integer-ns times kept exactly."""
    times = [ns_to_seconds_text(t) for t in trajectory.t_ns.tolist()]
    _write_rows(path, times, trajectory.positions_xyz, trajectory.quats_xyzw)


def _write_rows(path, times: list[str], positions_xyz, quats_xyzw) -> None:
    positions_xyz = np.asarray(positions_xyz, dtype=np.float64).reshape(-1, 3)
    quats_xyzw = np.asarray(quats_xyzw, dtype=np.float64).reshape(-1, 4)
    if not (len(times) == len(positions_xyz) == len(quats_xyzw)):
        raise ValueError(
            f"write_tum: {len(times)} times, {len(positions_xyz)} positions, "
            f"{len(quats_xyzw)} quaternions"
        )
    pose = np.hstack([positions_xyz, quats_xyzw])
    lines = [TUM_HEADER]
    rows = zip(times, pose.tolist(), strict=True)
    fmt = " ".join(["%.9f"] * pose.shape[1])  # the same digits as f"{v:.9f}", a third faster
    lines += [t + " " + fmt % tuple(row) for t, row in rows]
    atomic_write_text(path, "\n".join(lines) + "\n")


