"""Geometric verification of a loop candidate: descriptor matching, then PnP-RANSAC.

The query keyframe's 2D keypoints (all of them) are matched to those candidate features that
carry a 3D point (the "window" features, in the candidate camera frame); a robust PnP
estimator finds the query camera's pose from those 3D-2D pairs and refines it on the inliers,
and the loop is accepted when enough matches reproject within ``reproj_px``.
Deterministic: the RANSAC sees the correspondences in an order drawn from the ``rng`` given and
runs at most a fixed number of iterations.

Three robust estimators (``method``): ``poselib`` (the default), PoseLib's LO-MSAC over Lambda
Twist P3P with a robust bundle refinement (Larsson, "PoseLib - minimal solvers for camera pose
estimation", 2020; Persson and Nordberg, ECCV 2018), which spends about a tenth of OpenCV's time
per hypothesis; ``ransac``, OpenCV's classic RANSAC over the AP3P minimal solver (the default
until 2026-12-22: the bandwidth study's 60 paired runs found the same or better accuracy and 3 %
more loops with PoseLib, experiments/pnp_methods.yaml); and ``usac-fast``, OpenCV's USAC_FAST
(Raguram et al., "USAC: a universal framework for random sample consensus", TPAMI 2013: SPRT
stops hopeless hypotheses early, local optimisation refines the best).
Of OpenCV's other USAC presets, USAC_ACCURATE (graph-cut RANSAC) gives different answers on
repeated calls with the same input, so it is not offered. Every estimator ends with the same
acceptance test on the same reprojection errors.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

PNP_METHODS = ("ransac", "usac-fast", "poselib")


@dataclass(frozen=True, eq=False)
class KeyframeObs:
    """What verification needs of one keyframe.

    Attributes:
        keypoints_xy: (N, 2) pixel positions (x right, y down) of every feature.
        descriptors: (N, B) packed uint8 (binary) or (N, D) float32, one row per feature.
        points3d_cam: (M, 3) metres in this keyframe's camera frame; rows that are not finite
            (no depth) are ignored.
        point_index: (M,) which feature row each 3D point belongs to; None means the first M
            features (the window features come first, as in the keyframe message).
    """

    keypoints_xy: np.ndarray
    descriptors: np.ndarray
    points3d_cam: np.ndarray
    point_index: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = len(self.keypoints_xy)
        if np.shape(self.keypoints_xy) != (n, 2):
            raise ValueError(f"keypoints_xy must be (N, 2), got {np.shape(self.keypoints_xy)}")
        if len(self.descriptors) != n:
            raise ValueError(f"{len(self.descriptors)} descriptors for {n} keypoints")
        m = len(self.points3d_cam)
        if np.shape(self.points3d_cam) != (m, 3):
            raise ValueError(f"points3d_cam must be (M, 3), got {np.shape(self.points3d_cam)}")
        index = self.feature_of_point
        if len(index) != m or (m and (index.min() < 0 or index.max() >= n)):
            raise ValueError(f"point_index must hold {m} feature rows within 0..{n - 1}")

    @property
    def feature_of_point(self) -> np.ndarray:
        """(M,) int64 feature row of each 3D point."""
        if self.point_index is None:
            return np.arange(len(self.points3d_cam), dtype=np.int64)
        return np.asarray(self.point_index, dtype=np.int64)


@dataclass(frozen=True, eq=False)
class LoopCandidateResult:
    """Outcome of :func:`verify_loop`.

    ``T_cand_query`` (4x4) maps points in the query camera frame into the candidate camera
    frame (the query camera's pose seen from the candidate); None when no pose was found.
    ``reason`` says why a candidate was rejected ('' when accepted).
    """

    accepted: bool
    inliers: int
    matches: int
    T_cand_query: np.ndarray | None
    reason: str = ""
    rmse_px: float = float("nan")  # reprojection RMSE over the inliers


def verify_loop(
    query: KeyframeObs,
    candidate: KeyframeObs,
    K: np.ndarray,
    *,
    binary: bool,
    rng: np.random.Generator,
    ratio: float | None = 0.8,
    mutual: bool = True,
    min_inliers: int = 25,
    reproj_px: float = 3.0,
    ransac_iterations: int = 300,
    dist_coeffs: np.ndarray | None = None,
    method: str = "poselib",
) -> LoopCandidateResult:
    """Match ``query`` to ``candidate``'s 3D features and estimate ``T_cand_query`` by PnP-RANSAC.

    Args:
        K: 3x3 camera matrix of both keyframes (one camera model per robot team).
        binary: Hamming matching for packed binary descriptors, else L2.
        rng: orders the correspondences fed to RANSAC (its only randomness).
        ratio, mutual: the descriptor-matching filters (Lowe's ratio, mutual nearest neighbour).
        min_inliers: fewest inliers, after refinement, for the loop to be accepted.
        reproj_px: RANSAC and final inlier threshold on the reprojection error.
        dist_coeffs: distortion of the query keypoints (OpenCV order); None for undistorted.
        method: the robust estimator, one of :data:`PNP_METHODS`.

    The same as :func:`match_candidate`, then (with enough matches) ``rng.permutation`` of the
    matches and :func:`solve_pnp`; callers that run those steps apart (in threads) get the same
    result for the same permutation.
    """
    m = match_candidate(query, candidate, binary=binary, ratio=ratio, mutual=mutual)
    order = draw_order(m, rng, min_inliers)
    return solve_pnp(m, order, K, min_inliers=min_inliers, reproj_px=reproj_px,
                     ransac_iterations=ransac_iterations, dist_coeffs=dist_coeffs, method=method)


@dataclass(frozen=True, eq=False)
class Matches:
    """The 3D-2D correspondences of a query and a candidate (before RANSAC): ``object_pts``
    (M, 3) candidate-camera points and ``image_pts`` (M, 2) query pixels, in match order."""

    object_pts: np.ndarray
    image_pts: np.ndarray

    def __len__(self) -> int:
        return int(self.object_pts.shape[0])


def match_candidate(query: KeyframeObs, candidate: KeyframeObs, *, binary: bool,
                    ratio: float | None = 0.8, mutual: bool = True) -> Matches:
    """Match ``query``'s features to ``candidate``'s finite 3D features (no randomness)."""
    from descriptors.matching import match

    index = candidate.feature_of_point
    finite = np.all(np.isfinite(candidate.points3d_cam), axis=1)
    points3d = np.asarray(candidate.points3d_cam, dtype=np.float64)[finite]
    cand_desc = np.asarray(candidate.descriptors)[index[finite]]
    idx_q, idx_c, _ = match(query.descriptors, cand_desc, binary=binary, ratio=ratio, mutual=mutual)
    return Matches(points3d[idx_c], np.asarray(query.keypoints_xy, dtype=np.float64)[idx_q])


def draw_order(matches: Matches, rng: np.random.Generator, min_inliers: int) -> np.ndarray | None:
    """The order RANSAC sees the matches in, drawn from ``rng``; None (and no draw) when there
    are too few matches to verify."""
    n = len(matches)
    return rng.permutation(n) if n >= max(int(min_inliers), 4) else None


def solve_pnp(
    matches: Matches,
    order: np.ndarray | None,
    K: np.ndarray,
    *,
    min_inliers: int = 25,
    reproj_px: float = 3.0,
    ransac_iterations: int = 300,
    dist_coeffs: np.ndarray | None = None,
    method: str = "poselib",
) -> LoopCandidateResult:
    """PnP-RANSAC on ``matches`` seen in ``order`` (None: too few matches), refinement on the
    inliers, and the acceptance test. Deterministic for given inputs (OpenCV's RANSAC and
    PoseLib's seed their own generators on every call), so it may run in any thread."""
    import cv2

    if method not in PNP_METHODS:
        raise ValueError(f"PnP method {method!r} is not one of {PNP_METHODS}")
    min_inliers = max(int(min_inliers), 4)
    n_matches = len(matches)
    if order is None:
        return LoopCandidateResult(False, 0, n_matches, None,
                                   f"{n_matches} matches < {min_inliers}")

    object_pts = np.ascontiguousarray(matches.object_pts[order])
    image_pts = np.ascontiguousarray(matches.image_pts[order])
    K = np.asarray(K, dtype=np.float64)
    dist = np.zeros(5) if dist_coeffs is None else np.asarray(dist_coeffs, dtype=np.float64)
    args = (object_pts, image_pts, K, dist, reproj_px, ransac_iterations, min_inliers)
    found = _poselib_pnp(*args) if method == "poselib" else _opencv_pnp(*args, method)
    if isinstance(found, int):
        return LoopCandidateResult(False, found, n_matches, None,
                                   f"RANSAC: {found} inliers < {min_inliers}")
    rvec, tvec = found
    err_px, depth_m = _reprojection(object_pts, image_pts, K, dist, rvec, tvec)
    final = (err_px < reproj_px) & (depth_m > 0.0)
    n_inl = int(final.sum())
    R_query_cand = cv2.Rodrigues(rvec)[0]
    T_query_cand = np.eye(4)
    T_query_cand[:3, :3] = R_query_cand
    T_query_cand[:3, 3] = tvec.reshape(3)
    T_cand_query = np.linalg.inv(T_query_cand)
    rmse = float(np.sqrt(np.mean(err_px[final] ** 2))) if n_inl else float("nan")
    if n_inl < min_inliers:
        return LoopCandidateResult(
            False, n_inl, n_matches, T_cand_query, f"refined: {n_inl} inliers < {min_inliers}", rmse
        )
    return LoopCandidateResult(True, n_inl, n_matches, T_cand_query, "", rmse)


def _opencv_pnp(object_pts, image_pts, K, dist, reproj_px, iterations, min_inliers, method):
    """OpenCV's RANSAC (AP3P, or USAC_FAST) and LM on its inliers: ``(rvec, tvec)``, or the
    RANSAC's inlier count when it found fewer than ``min_inliers``."""
    import cv2

    # classic: the AP3P minimal solver, 3x faster hypotheses than EPnP
    flags = cv2.SOLVEPNP_AP3P if method == "ransac" else cv2.USAC_FAST
    ok, rvec, tvec, inl = cv2.solvePnPRansac(
        object_pts, image_pts, K, dist,
        iterationsCount=int(iterations), reprojectionError=float(reproj_px),
        confidence=0.999, flags=flags,
    )
    if not ok or inl is None or len(inl) < min_inliers:
        return 0 if inl is None else len(inl)
    inl = inl.reshape(-1)
    return cv2.solvePnPRefineLM(object_pts[inl], image_pts[inl], K, dist, rvec, tvec)


def poselib_camera(K: np.ndarray, dist: np.ndarray) -> dict:
    """PoseLib's camera of an OpenCV camera matrix (no skew) and distortion vector (4, 5 or 8
    coefficients, OpenCV order)."""
    K = np.asarray(K, dtype=np.float64)
    if abs(K[0, 1]) > 1e-12:
        raise ValueError("the poselib estimator needs a camera matrix without skew, "
                         f"got K[0,1] = {K[0, 1]}")
    d = np.asarray(dist, dtype=np.float64).reshape(-1)
    if d.size not in (4, 5, 8):
        raise ValueError("the poselib estimator takes 4, 5 or 8 distortion coefficients, "
                         f"got {d.size}")
    intrinsics = [K[0, 0], K[1, 1], K[0, 2], K[1, 2]]
    size = {"width": int(round(2 * K[0, 2])), "height": int(round(2 * K[1, 2]))}  # not used by PnP
    if not d.any():
        return {"model": "PINHOLE", "params": intrinsics, **size}
    if d.size == 4 or (d.size == 5 and d[4] == 0.0):
        return {"model": "OPENCV", "params": intrinsics + list(d[:4]), **size}
    full = intrinsics + list(np.pad(d, (0, 8 - d.size)))
    return {"model": "FULL_OPENCV", "params": full, **size}


def _poselib_pnp(object_pts, image_pts, K, dist, reproj_px, iterations, min_inliers):
    """PoseLib's LO-MSAC and robust refinement: ``(rvec, tvec)``, or the RANSAC's inlier count
    when it found fewer than ``min_inliers``. At most ``iterations`` hypotheses, stopping at
    99.9 % confidence like OpenCV's; its generator has a fixed seed, so the answer depends only
    on the inputs and their order."""
    import cv2
    import poselib

    ransac = {"max_iterations": int(iterations), "min_iterations": 0, "success_prob": 0.999,
              "max_reproj_error": float(reproj_px), "seed": 0}
    camera = poselib_camera(K, dist)
    pose, info = poselib.estimate_absolute_pose(image_pts, object_pts, camera, ransac, {})
    if info["num_inliers"] < min_inliers:
        return int(info["num_inliers"])
    return cv2.Rodrigues(np.asarray(pose.R))[0], np.asarray(pose.t, dtype=np.float64).reshape(3, 1)


def _reprojection(object_pts, image_pts, K, dist, rvec, tvec) -> tuple[np.ndarray, np.ndarray]:
    """Reprojection error (px) and depth in the query camera (m) of every correspondence."""
    import cv2

    projected, _ = cv2.projectPoints(object_pts, rvec, tvec, K, dist)
    err = np.linalg.norm(projected.reshape(-1, 2) - image_pts, axis=1)
    depth = (object_pts @ cv2.Rodrigues(rvec)[0].T + tvec.reshape(1, 3))[:, 2]
    return err, depth


def camera_to_body(T_cam_a_cam_b: np.ndarray, T_B_C: np.ndarray) -> np.ndarray:
    """A relative camera pose expressed between the bodies: ``T_B_C @ T_ca_cb @ inv(T_B_C)``."""
    from mrsim.geometry import inv_T

    return np.asarray(T_B_C) @ np.asarray(T_cam_a_cam_b) @ inv_T(T_B_C)
