"""Which frames of a sequence the realism statistics look at.

* spread frames: ``n`` frames evenly spread over the recording (per-frame statistics);
* static windows: runs of ``STATIC_GAP + 1`` frames over which the camera stays still (the pair
  at both ends gives the static BRIEF matches, the first two frames the temporal noise);
* moving windows: runs of ``max(MOVING_GAPS) + 1`` frames over which the camera moves all the
  time (KLT survival and BRIEF inliers against frame gap).

Still or moving comes from the ground truth where the sequence has one covering the frames
(camera speed and angular rate between consecutive frames), else from the images themselves
(median KLT motion of the corners between consecutive frames), and :class:`Selection` says
which it used.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

STATIC_GAP = 10
MOVING_GAPS = (1, 2, 5, 10)
# ground truth: still below both (EuRoC's Vicon jitter at rest reaches 0.02 m/s, 0.03 rad/s
# between 20 Hz frames), moving above either
STILL_SPEED_M_S, STILL_RATE_RAD_S = 0.03, 0.05
MOVING_SPEED_M_S, MOVING_RATE_RAD_S = 0.10, 0.10
# images: median corner motion between consecutive frames (real EuRoC at rest jitters by up to
# 0.75 px)
STILL_FLOW_PX, MOVING_FLOW_PX = 1.0, 2.0
MAX_IMAGE_CANDIDATES = 120  # windows examined when the images decide (KLT costs ~13 ms a pair)

FROM_GROUND_TRUTH = "ground truth"
FROM_IMAGES = "image motion"


@dataclass(frozen=True)
class Selection:
    spread: tuple[int, ...]
    static: tuple[int, ...]  # first frame of each static window (STATIC_GAP + 1 frames)
    moving: tuple[int, ...]  # first frame of each moving window (max(MOVING_GAPS) + 1 frames)
    motion_from: str  # FROM_GROUND_TRUTH or FROM_IMAGES
    still_steps: int  # frame-to-frame steps found still / moving among those examined
    moving_steps: int
    examined_steps: int


def spread_indices(n_frames: int, count: int) -> tuple[int, ...]:
    """``count`` frame indices evenly spread over ``0 .. n_frames - 1`` (all if fewer)."""
    if n_frames <= 0 or count <= 0:
        return ()
    return tuple(int(i) for i in np.unique(np.linspace(0, n_frames - 1, min(count, n_frames))
                                           .round().astype(int)))


def ground_truth_motion(sequence) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Camera speed (m/s) and angular rate (rad/s) from frame ``k`` to ``k + 1`` for the frames
    the ground truth covers: (frame indices k, speed, rate); ``None`` without ground truth."""
    from scipy.spatial.transform import Rotation

    if not getattr(sequence, "has_ground_truth", True):
        return None
    covered = sequence.frames_with_ground_truth()
    if len(covered) < 2:
        return None
    t_ns = np.asarray(sequence.frame_t_ns)[covered]
    T = sequence.ground_truth.poses_at(t_ns) @ sequence.cam0.T_B_C
    dt_s = np.diff(t_ns) * 1e-9
    speed = np.linalg.norm(np.diff(T[:, :3, 3], axis=0), axis=1) / dt_s
    rot = Rotation.from_matrix(T[:, :3, :3])
    rate = (rot[1:] * rot[:-1].inv()).magnitude() / dt_s
    consecutive = np.diff(covered) == 1
    return covered[:-1][consecutive], speed[consecutive], rate[consecutive]


def _windows(step_ok: np.ndarray, length: int) -> np.ndarray:
    """Starts ``s`` such that steps ``s .. s + length - 1`` are all ok (``step_ok`` indexed by
    frame: the step from frame k to k + 1)."""
    if length <= 0 or len(step_ok) < length:
        return np.zeros(0, dtype=int)
    run = np.convolve(step_ok.astype(int), np.ones(length, dtype=int), mode="valid")
    return np.flatnonzero(run == length)


def _pick(starts: np.ndarray, count: int, length: int) -> tuple[int, ...]:
    """Up to ``count`` of ``starts``, evenly spread; windows overlap only when there are too few
    disjoint ones."""
    starts = np.asarray(starts, dtype=int)
    if len(starts) == 0 or count <= 0:
        return ()
    disjoint = [int(starts[0])]
    for s in starts[1:]:
        if s >= disjoint[-1] + length:
            disjoint.append(int(s))
    pool = np.asarray(disjoint if len(disjoint) >= count else starts)
    idx = np.unique(np.linspace(0, len(pool) - 1, min(count, len(pool))).round().astype(int))
    return tuple(int(pool[i]) for i in idx)


def image_motion(sequence, starts: np.ndarray, length: int) -> dict[int, float]:
    """Median corner motion (px) of each frame step inside the windows beginning at ``starts``."""
    from mrsim.data.realism.stats import median_flow_px

    flow: dict[int, float] = {}
    for s in starts:
        for k in range(int(s), int(s) + length):
            if k not in flow:
                flow[k] = median_flow_px(sequence.image(k, 0), sequence.image(k + 1, 0))
    return flow


def select_frames(sequence, *, frames: int = 40, static_windows: int = 24,
                  moving_windows: int = 12) -> Selection:
    """The frames to measure in ``sequence`` (see the module docstring)."""
    n = len(sequence.frame_t_ns)
    static_len, moving_len = STATIC_GAP, max(MOVING_GAPS)
    motion = ground_truth_motion(sequence)
    if motion is not None:
        k, speed, rate = motion
        still = np.zeros(n, dtype=bool)
        moving = np.zeros(n, dtype=bool)
        still[k] = (speed < STILL_SPEED_M_S) & (rate < STILL_RATE_RAD_S)
        moving[k] = (speed > MOVING_SPEED_M_S) | (rate > MOVING_RATE_RAD_S)
        examined, source = len(k), FROM_GROUND_TRUTH
    else:
        length = max(static_len, moving_len)
        candidates = np.asarray(spread_indices(max(n - length, 0), MAX_IMAGE_CANDIDATES), int)
        flow = image_motion(sequence, candidates, length)
        still = np.zeros(n, dtype=bool)
        moving = np.zeros(n, dtype=bool)
        examined = np.zeros(n, dtype=bool)
        for step, px in flow.items():
            still[step], moving[step] = px < STILL_FLOW_PX, px > MOVING_FLOW_PX
            examined[step] = True
        examined, source = int(examined.sum()), FROM_IMAGES
    return Selection(
        spread=spread_indices(n, frames),
        static=_pick(_windows(still, static_len), static_windows, static_len),
        moving=_pick(_windows(moving, moving_len), moving_windows, moving_len),
        motion_from=source, still_steps=int(still.sum()), moving_steps=int(moving.sum()),
        examined_steps=int(examined),
    )
