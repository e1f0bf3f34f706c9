"""Keyframe policies: which frames become keyframes (pure functions over the odometry).

Besides the built-in ``rate``, ``motion`` and ``parallax``, installed packages add policies
through the entry point group ``mrsim.keyframe_policies``: the entry point is a function
``policy(frames: KeyframeInputs, spec: KeyframeSpec) -> mask`` returning an ``(n,)`` bool mask
(or sorted frame indices) whose first frame is a keyframe; ``keyframes: {policy: NAME}`` picks
it, and it may read any field of ``spec`` (``rate_hz``, ``min_translation_m``, ...).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mrsim.config.keyframe_policies import KEYFRAME_POLICIES, default_policies
from mrsim.config.scenario import KeyframeSpec
from mrsim.errors import ConfigError
BUILT_IN = "built-in"


@dataclass(frozen=True, eq=False)
class KeyframeInputs:
    """What a keyframe policy sees of one robot's replay (n frames)."""

    t_s: np.ndarray  # (n,) frame times, seconds
    T_odom_body: np.ndarray  # (n, 4, 4) the drifting odometry, body in the odometry frame
    T_odom_cam: np.ndarray  # (n, 4, 4) the feature camera in the odometry frame
    K: np.ndarray  # (3, 3) the feature camera's intrinsics


Policy = Callable[[KeyframeInputs, KeyframeSpec], np.ndarray]


def check_rate(spec: KeyframeSpec, camera_rate_hz: float) -> None:
    if spec.policy == "rate" and spec.rate_hz > camera_rate_hz + 1e-9:
        raise ConfigError(
            f"keyframes.rate_hz: {spec.rate_hz:g} is above the camera rate {camera_rate_hz:g} Hz; "
            f"allowed: 0 < rate_hz <= {camera_rate_hz:g}"
        )


def rate_keyframes(t_s: np.ndarray, rate_hz: float) -> np.ndarray:
    """Frames where the keyframe clock ticks: exactly ``rate_hz`` on average, the first frame
    always a keyframe."""
    if len(t_s) == 0:
        return np.zeros(0, dtype=bool)
    ticks = np.floor((t_s - t_s[0]) * rate_hz + 1e-9).astype(np.int64)
    is_kf = np.concatenate([[True], np.diff(ticks) > 0])
    return is_kf


def motion_keyframes(T_odom_body: np.ndarray, min_translation_m: float,
                     min_rotation_deg: float) -> np.ndarray:
    """A new keyframe when the odometry moved or turned enough since the last one."""
    n = len(T_odom_body)
    is_kf = np.zeros(n, dtype=bool)
    if n == 0:
        return is_kf
    is_kf[0] = True
    last = T_odom_body[0]
    cos_min = np.cos(np.radians(min_rotation_deg))
    for i in range(1, n):
        T = T_odom_body[i]
        moved = np.linalg.norm(T[:3, 3] - last[:3, 3]) >= min_translation_m
        R = last[:3, :3].T @ T[:3, :3]
        turned = (np.trace(R) - 1.0) / 2.0 <= cos_min
        if moved or turned:
            is_kf[i] = True
            last = T
    return is_kf


def parallax_keyframes(T_odom_cam: np.ndarray, K: np.ndarray, min_parallax_px: float,
                       depth_m: float = 4.0) -> np.ndarray:
    """A new keyframe when the mean image motion of a fronto-parallel grid of points at
    ``depth_m`` (seen in the last keyframe) exceeds ``min_parallax_px`` — VINS-Mono's parallax
    criterion, evaluated on the odometry instead of tracked features."""
    n = len(T_odom_cam)
    is_kf = np.zeros(n, dtype=bool)
    if n == 0:
        return is_kf
    is_kf[0] = True
    w, h = 2 * K[0, 2], 2 * K[1, 2]
    uu, vv = np.meshgrid(np.linspace(0.1 * w, 0.9 * w, 5), np.linspace(0.1 * h, 0.9 * h, 5))
    uv = np.stack([uu.ravel(), vv.ravel()], axis=1)
    rays = np.stack([(uv[:, 0] - K[0, 2]) / K[0, 0], (uv[:, 1] - K[1, 2]) / K[1, 1],
                     np.ones(len(uv))], axis=1) * depth_m
    last = T_odom_cam[0]
    for i in range(1, n):
        T_cur_last = np.linalg.inv(T_odom_cam[i]) @ last
        p = rays @ T_cur_last[:3, :3].T + T_cur_last[:3, 3]
        front = p[:, 2] > 0.1
        if not front.any():
            is_kf[i], last = True, T_odom_cam[i]
            continue
        proj = p[front, :2] / p[front, 2:3] * [K[0, 0], K[1, 1]] + [K[0, 2], K[1, 2]]
        if np.mean(np.linalg.norm(proj - uv[front], axis=1)) >= min_parallax_px:
            is_kf[i], last = True, T_odom_cam[i]
    return is_kf


def plugin_keyframes(name: str, policy: Policy, origin: str, frames: KeyframeInputs,
                     spec: KeyframeSpec) -> np.ndarray:
    """Run a plugin policy and check what it returns: an (n,) bool mask, first frame set."""
    where = f"keyframe policy plugin '{name}' ({origin})"
    n = len(frames.t_s)
    try:
        out = np.asarray(policy(frames, spec))
    except Exception as exc:  # noqa: BLE001 - the plugin's bug, reported as one line
        raise ConfigError(f"{where}: it raised {type(exc).__name__}: {exc}".splitlines()[0]
                          ) from None
    if out.dtype == bool and out.shape == (n,):
        mask = out
    elif out.ndim == 1 and (out.size == 0 or out.dtype.kind in "iu"):
        if out.size and (np.any(np.diff(out) <= 0) or out[0] < 0 or out[-1] >= n):
            raise ConfigError(f"{where}: returned indices that are not increasing within "
                              f"0..{n - 1}")
        mask = np.zeros(n, dtype=bool)
        mask[out.astype(np.int64)] = True
    else:
        raise ConfigError(f"{where}: returned shape {out.shape} dtype {out.dtype}; expected a "
                          f"({n},) bool mask or increasing frame indices")
    if n and not mask[0]:
        raise ConfigError(f"{where}: the first frame must be a keyframe")
    return mask


def select_keyframes(spec: KeyframeSpec, t_s: np.ndarray, T_odom_body: np.ndarray,
                     T_B_C: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Indices (into the given frames) of the keyframes."""
    if spec.policy not in KEYFRAME_POLICIES:
        policy, origin = default_policies().get(spec.policy)
        frames = KeyframeInputs(t_s, T_odom_body, T_odom_body @ T_B_C, K)
        return np.flatnonzero(plugin_keyframes(spec.policy, policy, origin, frames, spec))
    if spec.policy == "rate":
        mask = rate_keyframes(t_s, spec.rate_hz)
    elif spec.policy == "motion":
        mask = motion_keyframes(T_odom_body, spec.min_translation_m, spec.min_rotation_deg)
    else:
        mask = parallax_keyframes(T_odom_body @ T_B_C, K, spec.min_parallax_px)
    return np.flatnonzero(mask)
