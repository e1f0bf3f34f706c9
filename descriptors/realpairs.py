"""Matching on real camera frames with known geometry: simultaneous cam0/cam1 pairs of a EuRoC
ASL folder (e.g. V1_01's first seconds), the nearest thing to a real loop closure we hold.

The camera of the micro V1_01 set barely moves in its 4.7 s (3.6 mm, 0.2 deg), so consecutive
cam0 frames show no viewpoint change; the stereo pair does (a 0.11 m baseline: real parallax,
occlusions, two sensors' noise). For each pair: ``detect_corners`` (650, as a keyframe) on both
raw images, descriptors, mutual nearest neighbours with Lowe's ratio test, then

    - ``matches``: the mutual ratio matches;
    - ``inliers``: inliers of an essential matrix fitted by RANSAC (OpenCV, seeded) to the
      undistorted matches, as a loop verification counts them;
    - ``correct``: matches consistent with the calibrated stereo geometry (the true essential
      matrix from ``T_BS`` of both cameras): Sampson error < ``correct_px`` and a depth in
      ``DEPTH_RANGE_M``.

Reads the ASL layout itself (``cam*/data.csv``, ``cam*/sensor.yaml``): this package never imports
mrsim.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from descriptors.errors import DescriptorError

KEYFRAME_CORNERS = 650
DEPTH_RANGE_M = (0.3, 40.0)


@dataclass(frozen=True)
class PinholeRadtan:
    K: np.ndarray  # (3, 3)
    dist: np.ndarray  # (4,) k1 k2 p1 p2
    T_body_cam: np.ndarray  # (4, 4)


@dataclass(frozen=True)
class StereoFrames:
    name: str
    cam0: PinholeRadtan
    cam1: PinholeRadtan
    pairs: tuple[tuple[Path, Path], ...]  # simultaneous (cam0, cam1) PNG files

    @property
    def T_c1_c0(self) -> np.ndarray:
        return np.linalg.inv(self.cam1.T_body_cam) @ self.cam0.T_body_cam


def _read_camera(folder: Path) -> PinholeRadtan:
    import yaml

    path = folder / "sensor.yaml"
    if not path.is_file():
        raise DescriptorError(f"camera calibration not found: {path}")
    text = path.read_text().replace("%YAML:1.0", "")
    try:
        y = yaml.safe_load(text)
        fu, fv, cu, cv = (float(v) for v in y["intrinsics"])
        dist = np.asarray(y["distortion_coefficients"], np.float64)
        T = np.asarray(y["T_BS"]["data"], np.float64).reshape(4, 4)
    except (yaml.YAMLError, KeyError, TypeError, ValueError) as exc:
        raise DescriptorError(f"{path}: not a EuRoC camera sensor.yaml ({type(exc).__name__}: {exc})") from None
    if y.get("distortion_model") != "radial-tangential" or dist.shape != (4,):
        raise DescriptorError(f"{path}: distortion_model must be radial-tangential with 4 coefficients")
    return PinholeRadtan(np.array([[fu, 0, cu], [0, fv, cv], [0, 0, 1.0]]), dist, T)


def _frame_files(folder: Path) -> dict[int, Path]:
    csv = folder / "data.csv"
    if not csv.is_file():
        raise DescriptorError(f"frame list not found: {csv}")
    files = {}
    for line in csv.read_text().splitlines():
        if not line.strip() or line.startswith("#"):
            continue
        stamp, name = (s.strip() for s in line.split(",")[:2])
        path = folder / "data" / name
        if path.is_file():  # real sets list a few frames with no PNG
            files[int(stamp)] = path
    return files


def read_stereo_frames(asl_root: str | Path, *, every: int = 5) -> StereoFrames:
    """Every ``every``-th simultaneous cam0/cam1 pair of an ASL folder (``mav0`` or its parent)."""
    root = Path(asl_root)
    if (root / "mav0").is_dir():
        root = root / "mav0"
    if not (root / "cam0").is_dir() or not (root / "cam1").is_dir():
        raise DescriptorError(f"{asl_root} is not a EuRoC ASL folder with cam0 and cam1")
    left, right = _frame_files(root / "cam0"), _frame_files(root / "cam1")
    stamps = sorted(set(left) & set(right))[:: max(1, int(every))]
    if not stamps:
        raise DescriptorError(f"{asl_root}: no simultaneous cam0/cam1 frames")
    pairs = tuple((left[s], right[s]) for s in stamps)
    return StereoFrames(root.parent.name, _read_camera(root / "cam0"), _read_camera(root / "cam1"), pairs)


def _skew(t: np.ndarray) -> np.ndarray:
    return np.array([[0, -t[2], t[1]], [t[2], 0, -t[0]], [-t[1], t[0], 0.0]])


def sampson_px(E: np.ndarray, x0: np.ndarray, x1: np.ndarray, focal_px: float) -> np.ndarray:
    """Sampson distances (pixels, via ``focal_px``) of normalised matches x1^T E x0 = 0."""
    h0 = np.column_stack([x0, np.ones(len(x0))])
    h1 = np.column_stack([x1, np.ones(len(x1))])
    Ex0, Etx1 = h0 @ E.T, h1 @ E
    num = np.sum(h1 * Ex0, axis=1)
    den = Ex0[:, 0] ** 2 + Ex0[:, 1] ** 2 + Etx1[:, 0] ** 2 + Etx1[:, 1] ** 2
    return focal_px * np.abs(num) / np.sqrt(den + 1e-18)


def _depths(T_c1_c0: np.ndarray, x0: np.ndarray, x1: np.ndarray) -> np.ndarray:
    """Depth in camera 0 of each match (linear triangulation)."""
    import cv2

    P0 = np.hstack([np.eye(3), np.zeros((3, 1))])
    P1 = T_c1_c0[:3]
    X = cv2.triangulatePoints(P0, P1, x0.T.astype(np.float64), x1.T.astype(np.float64))
    return X[2] / np.where(np.abs(X[3]) > 1e-12, X[3], 1e-12)


def pair_metrics(descriptor, image0, image1, frames: StereoFrames, *, n_corners: int = KEYFRAME_CORNERS,
                 ratio: float = 0.8, ransac_px: float = 1.0, correct_px: float = 1.0) -> dict:
    """``matches``, ``inliers``, ``correct`` (see the module docstring) of one stereo pair."""
    import cv2

    from descriptors.corners import detect_corners
    from descriptors.matching import match

    kp0, kp1 = detect_corners(image0, n_corners), detect_corners(image1, n_corners)
    kept0, d0 = descriptor.compute(image0, kp0)
    kept1, d1 = descriptor.compute(image1, kp1)
    ia, ib, _ = match(d0, d1, binary=descriptor.binary, ratio=ratio, mutual=True)
    out = {"corners": int(min(len(kept0), len(kept1))), "matches": int(len(ia)), "inliers": 0, "correct": 0}
    if len(ia) < 5:
        return out
    p0 = kp0[kept0[ia]].astype(np.float64).reshape(-1, 1, 2)
    p1 = kp1[kept1[ib]].astype(np.float64).reshape(-1, 1, 2)
    x0 = cv2.undistortPoints(p0, frames.cam0.K, frames.cam0.dist).reshape(-1, 2)
    x1 = cv2.undistortPoints(p1, frames.cam1.K, frames.cam1.dist).reshape(-1, 2)
    focal = float(frames.cam0.K[0, 0])
    cv2.setRNGSeed(0)
    E, mask = cv2.findEssentialMat(x0, x1, np.eye(3), method=cv2.RANSAC, prob=0.999, threshold=ransac_px / focal)
    out["inliers"] = int(mask.sum()) if E is not None and mask is not None else 0
    T = frames.T_c1_c0
    E_true = _skew(T[:3, 3]) @ T[:3, :3]
    depth = _depths(T, x0, x1)
    ok = (sampson_px(E_true, x0, x1, focal) < correct_px) & (depth > DEPTH_RANGE_M[0]) & (depth < DEPTH_RANGE_M[1])
    out["correct"] = int(ok.sum())
    return out


def evaluate_stereo(descriptor, frames: StereoFrames, **kwargs) -> dict:
    """Mean ``matches``, ``inliers``, ``correct`` and ``precision`` (correct / matches) over the pairs."""
    import cv2

    rows = []
    for left, right in frames.pairs:
        image0 = cv2.imread(str(left), cv2.IMREAD_GRAYSCALE)
        image1 = cv2.imread(str(right), cv2.IMREAD_GRAYSCALE)
        if image0 is None or image1 is None:
            raise DescriptorError(f"cannot read frame {left if image0 is None else right}")
        rows.append(pair_metrics(descriptor, image0, image1, frames, **kwargs))
    mean = {k: float(np.mean([r[k] for r in rows])) for k in ("matches", "inliers", "correct")}
    mean["precision"] = mean["correct"] / mean["matches"] if mean["matches"] else float("nan")
    mean["pairs"] = len(rows)
    return mean
