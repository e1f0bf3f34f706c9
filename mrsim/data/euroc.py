"""EuRoC MAV datasets in the ASL folder layout.

::

    MH_01_easy/mav0/
      cam0/ sensor.yaml  data.csv (#timestamp [ns],filename)  data/<ns>.png   (8-bit grey)
      cam1/ (same)
      imu0/ sensor.yaml  data.csv (#timestamp [ns],w_RS_S_x..z [rad/s],a_RS_S_x..z [m/s^2])
      state_groundtruth_estimate0/ data.csv (t, p_RS_R xyz, q_RS wxyz, v_RS_R xyz, b_w xyz, b_a xyz)
      depth0/ sensor.yaml  data.csv  data/<ns>.png                       (mrsim's extension)

Real quirks handled: ``data.csv`` rows whose PNG is missing are dropped and counted
(``dropped_rows``); ground truth may start ~1 s after the first frame
(``frames_with_ground_truth()``); the ground-truth folder may be called ``gt0/``; cam1 frames
are paired with cam0 frames by timestamp (``cam1_t_ns``, -1 where unpaired). A camera folder
whose ``data/`` holds no PNG at all (written with ``--no-images``) keeps its timestamps, and
``image()`` then names the missing file.

``depth0/`` is not part of EuRoC: mrsim's ASL writer adds it for synthetic sequences. Each
PNG is 16-bit, registered to cam0 at the same timestamp (in the *undistorted* pinhole frame of
cam0's intrinsics when cam0 declares a distortion: features undistort cam0 onto it), in units of
``depth_scale_m_per_unit`` from ``depth0/sensor.yaml`` (millimetres, 0.001, by default);
0 means no depth and reads back as NaN.

Everything but the images is read when the sequence is opened, so a bad file fails early
with a ``DatasetError`` that names it (and the line).
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from mrsim.data.types import ImuData, PinholeCamera, Sequence, Trajectory
from mrsim.errors import DatasetError, allowed_list

GROUND_TRUTH_DIRS = ("state_groundtruth_estimate0", "gt0")
DEPTH_DIR = "depth0"
DEFAULT_DEPTH_SCALE_M_PER_UNIT = 0.001
STEREO_TOLERANCE_NS = 1_000_000  # cam1 frame paired with the cam0 frame within 1 ms
_DISTORTION_MODELS = {"radial-tangential": "radial-tangential", "radtan": "radial-tangential",
                      "plumb_bob": "radial-tangential", "none": "none"}
_SEQUENCE_NAME = re.compile(r"^(MH_\d\d|V\d_\d\d)")


# ---------------------------------------------------------------------------------------------
# files: sensor.yaml and data.csv


def read_sensor_yaml(path: Path) -> dict:
    """A ``sensor.yaml`` as a dict; OpenCV's ``%YAML:1.0`` directive is tolerated."""
    import yaml

    try:
        text = path.read_text()
    except FileNotFoundError:
        raise DatasetError(f"missing {path}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise DatasetError(f"cannot read {path}: {exc}") from None
    # keep line numbers: blank out the directive instead of deleting the line
    text = re.sub(r"^%YAML:?[ \d.]*$", "", text, flags=re.MULTILINE)
    text = text.replace("!!opencv-matrix", "")
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f", line {mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise DatasetError(f"{path}{where}: invalid YAML: {problem}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise DatasetError(f"{path}: expected a mapping of fields, got {type(data).__name__}")
    return data


def _field(data: dict, key: str, path: Path):
    if key not in data:
        raise DatasetError(f"{path}: missing field '{key}'")
    return data[key]


def _numbers(data: dict, key: str, path: Path, lengths: tuple[int, ...]) -> list[float]:
    value = _field(data, key, path)
    try:
        numbers = [float(v) for v in value]
    except (TypeError, ValueError):
        raise DatasetError(
            f"{path}: field '{key}' must be a list of numbers, got {value!r}"
        ) from None
    if len(numbers) not in lengths:
        allowed = " or ".join(str(n) for n in lengths)
        raise DatasetError(f"{path}: field '{key}' has {len(numbers)} values, expected {allowed}")
    return numbers


def _matrix_4x4(data: dict, key: str, path: Path) -> np.ndarray:
    value = _field(data, key, path)
    if not isinstance(value, dict) or "data" not in value:
        raise DatasetError(f"{path}: field '{key}' must be a matrix with rows, cols and data")
    rows, cols = value.get("rows", 4), value.get("cols", 4)
    numbers = _numbers(value, "data", path, (16,))
    if (rows, cols) != (4, 4):
        raise DatasetError(f"{path}: field '{key}' is {rows}x{cols}, expected 4x4")
    return np.asarray(numbers, dtype=np.float64).reshape(4, 4)


def camera_from_yaml(path: Path) -> PinholeCamera:
    """A :class:`PinholeCamera` from an EuRoC camera ``sensor.yaml``."""
    data = read_sensor_yaml(path)
    model = str(data.get("camera_model", "pinhole"))
    if model != "pinhole":
        raise DatasetError(f"{path}: camera_model '{model}' is not supported (allowed: pinhole)")
    fu, fv, cu, cv = _numbers(data, "intrinsics", path, (4,))
    width, height = (int(v) for v in _numbers(data, "resolution", path, (2,)))
    dist_model = str(data.get("distortion_model", "radial-tangential"))
    if dist_model not in _DISTORTION_MODELS:
        raise DatasetError(
            f"{path}: distortion_model '{dist_model}' is not supported "
            f"(allowed: {allowed_list(_DISTORTION_MODELS)})"
        )
    if "distortion_coefficients" in data:
        distortion = _numbers(data, "distortion_coefficients", path, (4, 5))
    else:
        distortion = [0.0, 0.0, 0.0, 0.0]
    return PinholeCamera(
        width_px=width,
        height_px=height,
        fu=fu,
        fv=fv,
        cu=cu,
        cv=cv,
        distortion_model=_DISTORTION_MODELS[dist_model],
        distortion=tuple(distortion),
        T_B_C=_matrix_4x4(data, "T_BS", path),
        rate_hz=float(data.get("rate_hz", 20.0)),
    )


def _csv_lines(path: Path) -> list[tuple[int, str]]:
    """(line number, text) of the data rows; ``#`` lines and a leading text header skipped."""
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise DatasetError(f"missing {path}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise DatasetError(f"cannot read {path}: {exc}") from None
    lines = [(n, ln.strip()) for n, ln in enumerate(text.splitlines(), start=1)]
    lines = [(n, ln) for n, ln in lines if ln and not ln.startswith("#")]
    if lines and re.search(r"[a-zA-Z]", lines[0][1].split(",", 1)[0]):  # a header without '#'
        lines = lines[1:]
    return lines


def _csv_rows(path: Path) -> list[tuple[int, list[str]]]:
    """(line number, fields) of the data rows."""
    return [(n, [f.strip() for f in ln.split(",")]) for n, ln in _csv_lines(path)]


def _timestamp(path: Path, line_no: int, text: str) -> int:
    if not text.isdigit():
        raise DatasetError(f"{path}, line {line_no}: timestamp {text!r} is not integer nanoseconds")
    return int(text)


def read_numeric_csv(path: Path, n_values: int, min_values: int | None = None):
    """``(t_ns (N,) int64, values (N, k) float64)`` of a ``timestamp,v1,..`` CSV.

    Rows need ``min_values`` (default ``n_values``) values after the timestamp; at most
    ``n_values`` are kept, and every row must have as many as the first.
    """
    min_values = n_values if min_values is None else min_values
    lines = _csv_lines(path)
    if not lines:
        raise DatasetError(f"{path} holds no data rows")
    width = lines[0][1].count(",")
    if width >= min_values and all(ln.count(",") == width for _, ln in lines):
        parsed = _parse_fast(lines, min(width, n_values))
        if parsed is not None:
            _check_increasing(path, parsed[0], lines)
            return parsed
    return _parse_slow(path, lines, width, n_values, min_values)


def _parse_fast(lines: list[tuple[int, str]], n_values: int):
    """numpy's C parser; ``None`` when some field does not parse (the slow path says where)."""
    import io

    text = "\n".join(ln for _, ln in lines)
    try:
        t_ns = np.loadtxt(io.StringIO(text), delimiter=",", usecols=0, dtype=np.int64, ndmin=1)
        values = np.loadtxt(io.StringIO(text), delimiter=",", usecols=range(1, 1 + n_values),
                            dtype=np.float64, ndmin=2)
    except ValueError:
        return None
    if np.any(t_ns < 0) or not all(ln.split(",", 1)[0].strip().isdigit() for _, ln in lines):
        return None
    return t_ns, values


def _parse_slow(path: Path, lines, width: int, n_values: int, min_values: int):
    t_ns = np.empty(len(lines), dtype=np.int64)
    values = np.empty((len(lines), min(width, n_values)), dtype=np.float64)
    for i, (line_no, line) in enumerate(lines):
        fields = [f.strip() for f in line.split(",")]
        if len(fields) - 1 != width or width < min_values:
            expected = max(width, min_values)
            raise DatasetError(
                f"{path}, line {line_no}: {len(fields) - 1} values after the timestamp, "
                f"expected {expected}"
            )
        t_ns[i] = _timestamp(path, line_no, fields[0])
        try:
            values[i] = [float(f) for f in fields[1 : 1 + values.shape[1]]]
        except ValueError:
            raise DatasetError(
                f"{path}, line {line_no}: not a number in {line!r}"
            ) from None
    _check_increasing(path, t_ns, lines)
    return t_ns, values


def _check_increasing(path: Path, t_ns: np.ndarray, rows) -> None:
    bad = np.flatnonzero(np.diff(t_ns) <= 0)
    if len(bad):
        line_no = rows[int(bad[0]) + 1][0]
        raise DatasetError(f"{path}, line {line_no}: timestamp does not increase")


def read_file_list_csv(path: Path) -> tuple[np.ndarray, list[str]]:
    """``(t_ns, file names)`` of a camera ``data.csv`` (``#timestamp [ns],filename``)."""
    rows = _csv_rows(path)
    t_ns = np.empty(len(rows), dtype=np.int64)
    names = []
    for i, (line_no, fields) in enumerate(rows):
        if len(fields) < 2 or not fields[1]:
            raise DatasetError(f"{path}, line {line_no}: expected 'timestamp,filename'")
        t_ns[i] = _timestamp(path, line_no, fields[0])
        names.append(fields[1])
    _check_increasing(path, t_ns, rows)
    return t_ns, names


# ---------------------------------------------------------------------------------------------
# IMU and ground truth


def read_imu(imu_dir: Path) -> ImuData:
    """``imu0/``: ``data.csv`` plus ``sensor.yaml`` (EuRoC's noise values when it is absent)."""
    t_ns, values = read_numeric_csv(imu_dir / "data.csv", 6)
    extra = imu_params_from_yaml(imu_dir / "sensor.yaml")
    return ImuData(t_ns=t_ns, gyro_rad_s=values[:, 0:3], accel_m_s2=values[:, 3:6], **extra)


def imu_params_from_yaml(yaml_path: Path) -> dict:
    """:class:`ImuData` keyword arguments (noise densities, rate, ``T_B_S``) from an IMU
    ``sensor.yaml``; empty when the file does not exist (EuRoC's values then apply)."""
    extra: dict = {}
    if yaml_path.exists():
        data = read_sensor_yaml(yaml_path)
        keys = {
            "gyro_noise_density": "gyroscope_noise_density",
            "gyro_random_walk": "gyroscope_random_walk",
            "accel_noise_density": "accelerometer_noise_density",
            "accel_random_walk": "accelerometer_random_walk",
            "rate_hz": "rate_hz",
        }
        for attr, key in keys.items():
            if key in data:
                try:
                    extra[attr] = float(data[key])
                except (TypeError, ValueError):
                    raise DatasetError(f"{yaml_path}: field '{key}' must be a number") from None
        if "T_BS" in data:
            extra["T_B_S"] = _matrix_4x4(data, "T_BS", yaml_path)
    return extra


def read_groundtruth_csv(path: Path) -> Trajectory:
    """EuRoC ground-truth CSV: pose (quaternion w,x,y,z), and velocity and biases when present.

    A non-identity ``T_BS`` in the ``sensor.yaml`` beside it maps the tracked frame to the body:
    poses are turned into body poses and velocities dropped (they would need the angular rate).
    """
    t_ns, v = read_numeric_csv(path, 16, min_values=7)
    quats_xyzw = v[:, [4, 5, 6, 3]]
    extras = {}
    if v.shape[1] >= 16:
        extras = {"velocities_m_s": v[:, 7:10], "gyro_bias_rad_s": v[:, 10:13],
                  "accel_bias_m_s2": v[:, 13:16]}
    trajectory = Trajectory(t_ns, v[:, 0:3], quats_xyzw, **extras)
    yaml_path = path.parent / "sensor.yaml"
    if yaml_path.exists():
        data = read_sensor_yaml(yaml_path)
        if "T_BS" in data:
            T_B_S = _matrix_4x4(data, "T_BS", yaml_path)
            if not np.allclose(T_B_S, np.eye(4)):
                trajectory = _to_body_frame(trajectory, T_B_S)
    return trajectory


def _to_body_frame(trajectory: Trajectory, T_B_S: np.ndarray) -> Trajectory:
    from scipy.spatial.transform import Rotation

    T_W_B = trajectory.poses_at(trajectory.t_ns) @ np.linalg.inv(T_B_S)
    quats = Rotation.from_matrix(T_W_B[:, :3, :3]).as_quat()
    return Trajectory(trajectory.t_ns, T_W_B[:, :3, 3], quats,
                      gyro_bias_rad_s=trajectory.gyro_bias_rad_s,
                      accel_bias_m_s2=trajectory.accel_bias_m_s2)


def read_ground_truth(path: str | os.PathLike) -> Trajectory:
    """A ground-truth file: EuRoC CSV (commas) or TUM text (spaces), told apart by content."""
    from mrsim.data.tum import read_tum

    path = Path(path)
    if not path.is_file():
        raise DatasetError(f"ground-truth file {path} does not exist")
    with open(path, errors="replace") as f:
        first = next((ln for ln in f if ln.strip() and not ln.startswith("#")), "")
    return read_groundtruth_csv(path) if "," in first else read_tum(path)


# ---------------------------------------------------------------------------------------------
# the folder


def resolve_mav0(path: str | os.PathLike) -> Path:
    """The ``mav0`` folder of a dataset given by its root or by ``mav0`` itself."""
    path = Path(path)
    if not path.exists():
        raise DatasetError(f"dataset folder {path} does not exist")
    if not path.is_dir():
        raise DatasetError(f"{path} is not a folder (expected an EuRoC ASL folder)")
    if (path / "mav0").is_dir():
        return path / "mav0"
    if path.name == "mav0" or (path / "cam0").is_dir():
        return path
    raise DatasetError(
        f"{path} is not an EuRoC ASL folder: missing mav0/ (expected mav0/cam0/data.csv and "
        "mav0/cam0/sensor.yaml)"
    )


def sequence_name(path: str | os.PathLike) -> str:
    """``.../MH_01_easy/mav0`` -> ``MH_01``; other folder names are kept as they are."""
    path = Path(os.path.abspath(path))
    folder = path.parent if path.name == "mav0" else path
    match = _SEQUENCE_NAME.match(folder.name)
    return match.group(1) if match else folder.name


class _FileList:
    """One image folder: timestamps and files, rows without a file dropped."""

    def __init__(self, sensor_dir: Path):
        self.dir = sensor_dir / "data"
        t_ns, names = read_file_list_csv(sensor_dir / "data.csv")
        present = set(os.listdir(self.dir)) if self.dir.is_dir() else set()
        keep = np.array([n in present for n in names], dtype=bool)
        self.images_present = bool(keep.any()) or not names
        if not self.images_present:  # folder written without images: keep the timestamps
            keep[:] = True
        self.t_ns = t_ns[keep]
        self.names = [n for n, k in zip(names, keep, strict=True) if k]
        self.dropped_rows = int((~keep).sum())

    def path(self, index: int) -> Path:
        return self.dir / self.names[index]


def _pair_by_timestamp(t0_ns: np.ndarray, t1_ns: np.ndarray, tolerance_ns: int) -> np.ndarray:
    """For each ``t0``, the index of the nearest ``t1`` within tolerance, else -1."""
    if len(t1_ns) == 0:
        return np.full(len(t0_ns), -1, dtype=np.int64)
    right = np.clip(np.searchsorted(t1_ns, t0_ns), 0, len(t1_ns) - 1)
    left = np.clip(right - 1, 0, len(t1_ns) - 1)
    nearest = np.where(np.abs(t1_ns[left] - t0_ns) < np.abs(t1_ns[right] - t0_ns), left, right)
    return np.where(np.abs(t1_ns[nearest] - t0_ns) <= tolerance_ns, nearest, -1)


class EurocSequence(Sequence):
    """An EuRoC ASL folder on disk (the dataset root or its ``mav0``); images load lazily.

    ``ground_truth=`` names a TUM or EuRoC-CSV file to use instead of the folder's own.
    """

    source = "euroc"

    def __init__(
        self,
        path: str | os.PathLike,
        *,
        ground_truth: str | os.PathLike | None = None,
        name: str | None = None,
    ):
        self.mav0 = resolve_mav0(path)
        missing = [
            f"mav0/cam0/{f}"
            for f in ("data.csv", "sensor.yaml")
            if not (self.mav0 / "cam0" / f).is_file()
        ]
        if missing:
            raise DatasetError(f"{path} is not an EuRoC ASL folder: missing {', '.join(missing)}")
        self.origin = str(path)
        self.name = name or sequence_name(self.mav0)

        self.cam0 = camera_from_yaml(self.mav0 / "cam0" / "sensor.yaml")
        self._cams = [_FileList(self.mav0 / "cam0")]
        if len(self._cams[0].t_ns) == 0:
            raise DatasetError(f"{self.mav0 / 'cam0' / 'data.csv'} lists no frames")
        self.frame_t_ns = self._cams[0].t_ns
        self.dropped_rows = {"cam0": self._cams[0].dropped_rows}

        self.cam1 = None
        self._cam1_index = np.full(len(self.frame_t_ns), -1, dtype=np.int64)
        if (self.mav0 / "cam1").is_dir():
            self.cam1 = camera_from_yaml(self.mav0 / "cam1" / "sensor.yaml")
            self._cams.append(_FileList(self.mav0 / "cam1"))
            self.dropped_rows["cam1"] = self._cams[1].dropped_rows
            self._cam1_index = _pair_by_timestamp(
                self.frame_t_ns, self._cams[1].t_ns, STEREO_TOLERANCE_NS
            )

        imu_dir = self.mav0 / "imu0"
        self.imu = read_imu(imu_dir) if (imu_dir / "data.csv").exists() else None

        self.ground_truth_path = self._find_ground_truth(ground_truth)
        self._ground_truth = (
            read_ground_truth(self.ground_truth_path) if self.ground_truth_path else None
        )

        self._depth, self._depth_index, self.depth_scale_m_per_unit = self._open_depth()

    # -- ground truth ---------------------------------------------------------------------

    def _find_ground_truth(self, explicit) -> Path | None:
        if explicit is not None:
            return Path(explicit)
        for folder in GROUND_TRUTH_DIRS:
            candidate = self.mav0 / folder / "data.csv"
            if candidate.is_file():
                return candidate
        return None

    @property
    def has_ground_truth(self) -> bool:
        return self._ground_truth is not None

    @property
    def ground_truth(self) -> Trajectory:  # type: ignore[override]
        if self._ground_truth is None:
            raise DatasetError(
                f"{self.origin} has no ground truth: expected mav0/{GROUND_TRUTH_DIRS[0]}/data.csv "
                f"or mav0/{GROUND_TRUTH_DIRS[1]}/data.csv, or give a TUM file (ground_truth=...)"
            )
        return self._ground_truth

    @property
    def ground_truth_offset_s(self) -> float:
        """How long after the first cam0 frame the ground truth starts (negative: before)."""
        return (self.ground_truth.t_start_ns - int(self.frame_t_ns[0])) * 1e-9

    # -- images -----------------------------------------------------------------------------

    @property
    def cam1_t_ns(self) -> np.ndarray:
        """Per cam0 frame, the paired cam1 timestamp, or -1 where cam1 has no frame."""
        if self.cam1 is None:
            return self._cam1_index.copy()
        return np.where(self._cam1_index >= 0, self._cams[1].t_ns[self._cam1_index], -1)

    def stereo_frames(self) -> np.ndarray:
        """Indices of cam0 frames that have a cam1 partner."""
        return np.flatnonzero(self._cam1_index >= 0)

    @property
    def images_present(self) -> bool:
        """False when the folder was written without images (timestamps only)."""
        return self._cams[0].images_present

    def image_path(self, index: int, cam: int = 0) -> Path:
        if cam == 0:
            return self._cams[0].path(int(index))
        if cam != 1:
            raise ValueError(f"cam must be 0 or 1, got {cam}")
        if self.cam1 is None:
            raise DatasetError(f"{self.origin} has no cam1")
        j = int(self._cam1_index[index])
        if j < 0:
            raise DatasetError(
                f"{self.origin}: cam0 frame {index} (t={int(self.frame_t_ns[index])} ns) has no "
                "cam1 frame within 1 ms"
            )
        return self._cams[1].path(j)

    def image(self, index: int, cam: int = 0) -> np.ndarray:
        import cv2

        path = self.image_path(index, cam)
        camera = self.cam0 if cam == 0 else self.cam1
        img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        if img is None:
            what = "missing" if not path.exists() else "unreadable"
            raise DatasetError(f"cannot read image {path} ({what})")
        if img.shape != (camera.height_px, camera.width_px):
            raise DatasetError(
                f"image {path} is {img.shape[1]}x{img.shape[0]}, but sensor.yaml says "
                f"{camera.width_px}x{camera.height_px}"
            )
        return img

    # -- depth (mrsim extension) --------------------------------------------------------------

    def _open_depth(self):
        depth_dir = self.mav0 / DEPTH_DIR
        if not (depth_dir / "data.csv").is_file():
            return None, None, DEFAULT_DEPTH_SCALE_M_PER_UNIT
        scale = DEFAULT_DEPTH_SCALE_M_PER_UNIT
        yaml_path = depth_dir / "sensor.yaml"
        if yaml_path.exists():
            data = read_sensor_yaml(yaml_path)
            try:
                scale = float(data.get("depth_scale_m_per_unit", scale))
            except (TypeError, ValueError):
                raise DatasetError(
                    f"{yaml_path}: field 'depth_scale_m_per_unit' must be a number"
                ) from None
            if not scale > 0:
                raise DatasetError(f"{yaml_path}: depth_scale_m_per_unit must be > 0, got {scale}")
        files = _FileList(depth_dir)
        if not files.images_present:
            return None, None, scale
        index = _pair_by_timestamp(self.frame_t_ns, files.t_ns, 0)
        return files, index, scale

    @property
    def has_depth(self) -> bool:
        return self._depth is not None

    def depth(self, index: int) -> np.ndarray | None:
        """cam0 depth in metres (float32, NaN where unknown), or None when not recorded."""
        import cv2

        if self._depth is None or self._depth_index[index] < 0:
            return None
        path = self._depth.path(int(self._depth_index[index]))
        raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if raw is None:
            raise DatasetError(f"cannot read depth image {path}")
        if raw.dtype != np.uint16 or raw.ndim != 2:
            raise DatasetError(f"depth image {path} must be a 16-bit single-channel PNG")
        depth_m = raw.astype(np.float32) * np.float32(self.depth_scale_m_per_unit)
        depth_m[raw == 0] = np.nan
        return depth_m

    def __repr__(self) -> str:
        return f"EurocSequence({self.origin!r}, name={self.name!r}, frames={len(self.frame_t_ns)})"
