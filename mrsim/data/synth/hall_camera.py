"""The camera of the machine-hall appearances: from exact geometry to a raw EuRoC-like frame.

One frame, in order (what a global-shutter MT9V034 behind EuRoC's lens records):

1. **Albedo and geometry**: the rasteriser draws the hall's albedo and inverse depth (and which
   face each light sample sees) on a pinhole *canvas* wide enough to cover the lens's field of
   view, at 0.8x cam0's focal length (1.2x the raw pixel count instead of 1.9x).
2. **Light**: at every 8th raw pixel the seen surface point and its normal give the irradiance of
   the recording's lighting state (:mod:`.lighting`); the coarse light field is interpolated.
3. **Auto-exposure**: exposure time and analog gain (within the appearance's limits) bring the
   frame's mean grey towards the target; a slow deterministic drift stands for the controller's
   lag and its tolerance band.
4. **Motion blur**: each surface point's image motion between the start and end of the exposure
   (the true poses at ``t -+ exposure/2``) is the blur vector; the raw frame averages as many
   shifted samples along it as its length needs.
5. **Lens**: EuRoC's radial-tangential distortion (the raw frame samples the canvas through the
   inverse of the undistortion map), vignetting, and a small Gaussian point-spread function.
6. **Sensor**: shot noise (variance proportional to the signal) and read noise, both scaled by the
   gain; rounding and saturation to 8 bits.

Depth stays exact: :meth:`HallCamera.record` returns the depth of the *undistorted* pinhole camera
(cam0's ``K``, 752 x 480; each pixel takes the exact depth of the nearest canvas pixel), the frame
in which the feature pipeline undistorts its corners, as it does for real EuRoC frames. Everything is deterministic in (seed, camera, timestamp).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mrsim.data.synth.appearance import Appearance
from mrsim.data.synth.lighting import LightingState
from mrsim.data.types import PinholeCamera

HALL_CAMERA_VERSION = 1  # bump whenever a recorded frame's pixels change (cache keys carry it)
COARSE_PX = 8  # light and blur are computed at every 8th pixel and interpolated
CANVAS_SCALE = 0.8  # canvas focal length / cam0's: covers the lens's field of view with 1.2x
# the raw pixels; the lens resampling then softens the centre a little (part of the optics)
EXPOSURE_REF_S = 0.012  # exposure time that maps albedo x irradiance 1.0 to 255 at gain 1
MAX_BLUR_SAMPLES = 6
BLUR_SAMPLE_PX = 1.5  # one shifted sample per 1.5 px of blur (bilinear fills in between)
_CANVAS_MARGIN_PX = 3


@dataclass(frozen=True)
class Exposure:
    """What the auto-exposure chose for one frame."""

    exposure_s: float
    gain: float


def undistorted_grid(camera: PinholeCamera) -> tuple[np.ndarray, np.ndarray]:
    """For every raw (distorted) pixel, its undistorted pinhole pixel coordinates (float32)."""
    import cv2

    w, h = int(camera.width_px), int(camera.height_px)
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    if not camera.is_distorted:
        return u.astype(np.float32), v.astype(np.float32)
    pts = np.stack([u.ravel(), v.ravel()], axis=1).reshape(-1, 1, 2)
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-6)
    und = cv2.undistortPoints(pts, camera.K, np.asarray(camera.distortion, np.float64),
                              R=None, P=camera.K, criteria=criteria).reshape(h, w, 2)
    return und[..., 0].astype(np.float32), und[..., 1].astype(np.float32)


class HallCamera:
    """Records raw frames of ``world`` for one declared (possibly distorted) camera."""

    def __init__(self, world, camera: PinholeCamera, appearance: Appearance, seed: int,
                 cam_index: int = 0):
        import cv2

        from mrsim.data.synth.render import Renderer

        self.world, self.camera, self.appearance = world, camera, appearance
        self.seed, self.cam_index = int(seed), int(cam_index)
        self.width, self.height = int(camera.width_px), int(camera.height_px)
        ux, uy = undistorted_grid(camera)  # raw pixel -> undistorted pixel of K
        sc, m = CANVAS_SCALE, _CANVAS_MARGIN_PX
        lo_x, hi_x = min(float(ux.min()), 0.0), max(float(ux.max()), self.width - 1.0)
        lo_y, hi_y = min(float(uy.min()), 0.0), max(float(uy.max()), self.height - 1.0)
        cu_c = sc * (camera.cu - lo_x) + m  # canvas principal point
        cv_c = sc * (camera.cv - lo_y) + m
        canvas_w = int(np.ceil(sc * (hi_x - lo_x))) + 2 * m + 1
        canvas_h = int(np.ceil(sc * (hi_y - lo_y))) + 2 * m + 1
        self.canvas = PinholeCamera(canvas_w, canvas_h, camera.fu * sc, camera.fv * sc, cu_c, cv_c)
        self.renderer = Renderer(world, self.canvas, mip_bias=appearance.mip_bias)

        def to_canvas(x, y):
            return ((sc * (x - camera.cu) + cu_c).astype(np.float32),
                    (sc * (y - camera.cv) + cv_c).astype(np.float32))

        self.map_x, self.map_y = to_canvas(ux, uy)
        gu, gv = np.meshgrid(np.arange(self.width, dtype=np.float64),
                             np.arange(self.height, dtype=np.float64))
        self._depth_x, self._depth_y = to_canvas(gu, gv)  # undistorted K pixel -> canvas
        s = COARSE_PX
        self._cx = self.map_x[s // 2 :: s, s // 2 :: s]
        self._cy = self.map_y[s // 2 :: s, s // 2 :: s]
        self._ci = np.clip(np.rint(self._cx).astype(np.int32), 0, canvas_w - 1)
        self._cj = np.clip(np.rint(self._cy).astype(np.int32), 0, canvas_h - 1)
        self._coarse_flat = (self._cj.astype(np.intp) * canvas_w + self._ci).ravel()
        self._normals32 = world.faces.normal_xyz.astype(np.float32)  # what the light uses
        self._K_inv = np.linalg.inv(self.canvas.K)
        rays = np.stack([self._cx, self._cy, np.ones_like(self._cx)], axis=-1) @ self._K_inv.T
        self._rays = rays.reshape(-1, 3)  # camera-frame rays (z = 1) of the coarse samples
        yy, xx = np.mgrid[0 : self.height, 0 : self.width].astype(np.float32)
        r2 = ((xx - camera.cu) ** 2 + (yy - camera.cv) ** 2) / (
            (self.width / 2) ** 2 + (self.height / 2) ** 2)
        vignette = 1.0 - (1.0 - appearance.vignette_at_corner) * r2
        self._vignette_coarse = np.ascontiguousarray(vignette[s // 2 :: s, s // 2 :: s])
        rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(
            [self.seed, 0xCA3, self.cam_index])))
        self._noise = rng.standard_normal((2 * self.height, 2 * self.width), np.float32)
        self._drift_periods_s = rng.uniform(6.0, 40.0, size=3)
        self._drift_phases = rng.uniform(0.0, 2 * np.pi, size=3)
        self._cv2 = cv2

    # -- the steps -----------------------------------------------------------------------------

    def _light(self, T_world_cam, inv_depth, ids, lighting: LightingState):
        """Coarse irradiance (h, w), world points (h*w, 3) and which samples saw a surface."""
        iz = np.ascontiguousarray(inv_depth).ravel().take(self._coarse_flat)
        face = ids
        seen = (iz > 0) & (face >= 0)
        R, C = T_world_cam[:3, :3], T_world_cam[:3, 3]
        if seen.all():  # (the usual case) the same arithmetic without the masking
            points = (self._rays / iz[:, None]) @ R.T + C
            light = lighting.irradiance(points, self._normals32.take(face, axis=0))
            return light.reshape(self._cx.shape), points, seen
        points = np.zeros((iz.size, 3), np.float64)
        seen_points = (self._rays[seen] / iz[seen, None]) @ R.T + C
        points[seen] = seen_points
        light = np.full(iz.size, lighting.ambient, np.float32)
        if seen.any():
            light[seen] = lighting.irradiance(seen_points, self._normals32[face[seen]])
        return light.reshape(self._cx.shape), points, seen

    def _expose(self, albedo_coarse, light, t_s: float | None) -> Exposure:
        a = self.appearance
        scene = float(np.mean(albedo_coarse * light * self._vignette_coarse))
        wanted = a.target_grey_dn / (255.0 * max(scene, 1e-6))  # (exposure / ref) * gain
        if t_s is not None:
            phase = 2 * np.pi * t_s / self._drift_periods_s + self._drift_phases
            wanted *= float(np.exp(0.06 * np.sum(np.sin(phase))))
        exposure_s = float(np.clip(wanted * EXPOSURE_REF_S, a.exposure_min_s, a.exposure_max_s))
        gain = float(np.clip(wanted * EXPOSURE_REF_S / exposure_s, 1.0, a.gain_max))
        return Exposure(exposure_s, gain)

    def _blur_vectors(self, points, seen, T_start, T_end):
        """Coarse image motion (h, w, 2) over the exposure, in canvas pixels."""
        out = np.zeros((points.shape[0], 2), np.float32)
        if T_start is None or not seen.any():
            return out.reshape(*self._cx.shape, 2)
        K = self.canvas.K
        ends = []
        seen_points = points if seen.all() else points[seen]
        for T in (T_start, T_end):
            pc = (seen_points - T[:3, 3]) @ T[:3, :3]
            z = np.maximum(pc[:, 2], 1e-3)
            ends.append(np.stack([K[0, 0] * pc[:, 0] / z + K[0, 2],
                                  K[1, 1] * pc[:, 1] / z + K[1, 2]], axis=1))
        out[seen] = ends[1] - ends[0]
        return out.reshape(*self._cx.shape, 2)

    def _sample(self, ideal, blur):
        """The raw-frame albedo: the canvas seen through the lens, averaged along the blur."""
        cv2 = self._cv2
        length = float(np.sqrt(np.max(np.sum(blur**2, axis=-1)))) if blur.size else 0.0
        n = int(np.clip(np.ceil(length / BLUR_SAMPLE_PX), 1, MAX_BLUR_SAMPLES))
        if n == 1:
            return cv2.remap(ideal, self.map_x, self.map_y, cv2.INTER_LINEAR,
                             borderMode=cv2.BORDER_REPLICATE).astype(np.float32)
        size = (self.width, self.height)
        bx = cv2.resize(np.ascontiguousarray(blur[..., 0]), size, interpolation=cv2.INTER_LINEAR)
        by = cv2.resize(np.ascontiguousarray(blur[..., 1]), size, interpolation=cv2.INTER_LINEAR)
        acc = np.zeros((self.height, self.width), np.float32)
        for k in range(n):
            f = np.float32((k + 0.5) / n - 0.5)
            sample = cv2.remap(ideal, cv2.scaleAdd(bx, f, self.map_x),
                               cv2.scaleAdd(by, f, self.map_y), cv2.INTER_LINEAR,
                               borderMode=cv2.BORDER_REPLICATE)
            cv2.accumulate(sample, acc)
        return acc * np.float32(1.0 / n)

    def _sensor(self, signal_dn, exposure: Exposure, stamp: int) -> np.ndarray:
        cv2, a = self._cv2, self.appearance
        rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(
            [self.seed, 0x5E5, self.cam_index, stamp & 0xFFFFFFFF, (stamp >> 32) & 0xFFFFFFFF])))
        oy, ox = rng.integers(0, self.height), rng.integers(0, self.width)
        field = self._noise[oy : oy + self.height, ox : ox + self.width]
        g = exposure.gain
        # noise variance: shot (proportional to the signal, which is never negative) + read
        var = cv2.addWeighted(signal_dn, float(a.shot_noise_dn2_per_dn * g), signal_dn, 0.0,
                              float((a.read_noise_dn * g) ** 2))
        noisy = cv2.add(signal_dn, cv2.multiply(field, cv2.sqrt(var)))
        cv2.max(noisy, 0.0, dst=noisy)
        return cv2.convertScaleAbs(noisy)  # rounds and saturates to 0..255

    # -- one frame -----------------------------------------------------------------------------

    def record(self, T_world_cam: np.ndarray, lighting: LightingState, *, t_s: float | None,
               stamp: int, pose_at=None,
               poses_at=None) -> tuple[np.ndarray, np.ndarray, Exposure]:
        """Raw uint8 frame, exact undistorted depth (float32 m, NaN where nothing is seen) and
        the exposure, for the camera at ``T_world_cam`` (mid-exposure). ``pose_at(dt_s)`` gives
        the camera pose ``dt_s`` seconds from mid-exposure (None: a still camera, no blur);
        ``poses_at(dts_s)`` instead gives the (N, 4, 4) poses at several offsets at once."""
        cv2, a = self._cv2, self.appearance
        T = np.asarray(T_world_cam, np.float64)
        ideal, inv_depth, ids = self.renderer.render(T, face_ids=(self._ci, self._cj))
        light, points, seen = self._light(T, inv_depth, ids, lighting)
        albedo_coarse = ideal.ravel().take(self._coarse_flat).reshape(self._cx.shape).astype(
            np.float32) * np.float32(1 / 255)
        exposure = self._expose(albedo_coarse, light, t_s)
        T_start = T_end = None
        half_s = exposure.exposure_s / 2
        if a.motion_blur and poses_at is not None:
            T_start, T_end = poses_at((-half_s, half_s))
        elif a.motion_blur and pose_at is not None:
            T_start, T_end = pose_at(-half_s), pose_at(half_s)
        blur = self._blur_vectors(points, seen, T_start, T_end)
        albedo_dn = self._sample(ideal, blur)
        scale = np.float32(exposure.exposure_s / EXPOSURE_REF_S * exposure.gain)
        if self.cam_index == 1:
            scale *= np.float32(a.cam1_gain)
        gain_coarse = light * self._vignette_coarse * scale
        gain_full = cv2.resize(gain_coarse, (self.width, self.height),
                               interpolation=cv2.INTER_LINEAR)
        signal = cv2.multiply(albedo_dn, gain_full)
        if a.optics_blur_px > 0:
            signal = cv2.GaussianBlur(signal, (0, 0), a.optics_blur_px)
        raw = self._sensor(signal, exposure, stamp)
        return raw, self._standard_depth(inv_depth), exposure

    def _standard_depth(self, inv_depth: np.ndarray) -> np.ndarray:
        """Depth at every pixel of the undistorted camera ``K``: the nearest canvas pixel's
        (nearest, so that depth is never mixed across an occlusion edge)."""
        cv2 = self._cv2
        iz = cv2.remap(inv_depth, self._depth_x, self._depth_y, cv2.INTER_NEAREST,
                       borderMode=cv2.BORDER_CONSTANT, borderValue=0.0)
        depth = cv2.divide(1.0, iz)
        if cv2.minMaxLoc(iz)[0] <= 0:
            depth[iz <= 0] = np.nan
        return depth
