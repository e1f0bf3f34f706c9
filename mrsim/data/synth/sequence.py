"""Synthetic EuRoC-format sequences: a flight through the hall, rendered on demand.

``make_sequence("MH_01", seed=0)`` gives a :class:`SyntheticSequence`: EuRoC's stereo geometry
(752x480 at 20 Hz, cam0/cam1 intrinsics of cam0, EuRoC's real ``T_BS`` extrinsics, declared
distortion-free), ground truth ``T_world_body`` at 200 Hz with velocities and IMU biases, and a
200 Hz IMU. Images and depth are rendered when first asked for and the last few frames kept in
memory, so asking for ``image(i)`` and then ``depth(i)`` renders once. Grey frames asked for on
their own are also kept in the frame cache (see :mod:`mrsim.data.synth.cache`); a frame whose
depth is asked for too (the feature path) is not, since depth is not cached and its reader has to
render again anyway: a cold run writes no frames.
"""

from __future__ import annotations

import hashlib
import weakref
from collections import OrderedDict

import numpy as np

from mrsim.data.synth.appearance import (
    DEFAULT_APPEARANCE, EUROC_CAM0_DISTORTION, EUROC_CAM1_DISTORTION, Appearance, get_appearance,
)
from mrsim.data.synth.photometric import DEFAULT_PHOTOMETRIC, Photometric, PhotometricParams
from mrsim.data.synth.trajectories import PLANS
from mrsim.data.types import ImuData, PinholeCamera, Sequence, Trajectory
from mrsim.errors import ConfigError, DatasetError, allowed_list, did_you_mean

KNOWN_SEQUENCES: tuple[str, ...] = tuple(PLANS)
T0_NS = 1_403_636_580_000_000_000  # first timestamp of every synthetic sequence
IMU_RATE_HZ = 200
CAMERA_RATE_HZ = 20
RENDER_VERSION = 1  # bump when the renderer's output changes, so cached frames are not reused
_MEMO_FRAMES = 6

# EuRoC's VI-sensor extrinsics (camera -> body), from its cam0/cam1 sensor.yaml
T_B_C0 = np.array([
    [0.0148655429818, -0.999880929698, 0.00414029679422, -0.0216401454975],
    [0.999557249008, 0.0149672133247, 0.025715529948, -0.064676986768],
    [-0.0257744366974, 0.00375618835797, 0.999660727178, 0.00981073058949],
    [0.0, 0.0, 0.0, 1.0],
])
T_B_C1 = np.array([
    [0.0125552670891, -0.999755099723, 0.0182237714554, -0.0198435579556],
    [0.999598781151, 0.0130119051815, 0.0251588363115, 0.0453689425024],
    [-0.0253898008918, 0.0179005838253, 0.999517347078, 0.00786212447038],
    [0.0, 0.0, 0.0, 1.0],
])


def euroc_camera(T_B_C: np.ndarray, distortion=(0.0, 0.0, 0.0, 0.0)) -> PinholeCamera:
    """EuRoC cam0's pinhole geometry with ``distortion`` (radial-tangential k1 k2 p1 p2; the
    ``easy`` world renders and declares none)."""
    return PinholeCamera(
        width_px=752, height_px=480, fu=458.654, fv=457.296, cu=367.215, cv=248.375,
        distortion_model="radial-tangential", distortion=tuple(float(d) for d in distortion),
        T_B_C=np.array(T_B_C, dtype=np.float64), rate_hz=float(CAMERA_RATE_HZ),
    )


class SyntheticSequence(Sequence):
    """One synthetic recording (see the module docstring). ``render`` draws any pose."""

    source = "synthetic"

    def __init__(self, name: str, seed: int, origin: str, ground_truth: Trajectory,
                 imu: ImuData, photometric: PhotometricParams = DEFAULT_PHOTOMETRIC,
                 appearance: str | Appearance = "easy"):
        self.name = name
        self.seed = int(seed)
        self.origin = origin
        self.appearance = get_appearance(appearance)
        lens = self.appearance.distortion
        self.cam0 = euroc_camera(T_B_C0, EUROC_CAM0_DISTORTION if lens else (0.0,) * 4)
        self.cam1 = euroc_camera(T_B_C1, EUROC_CAM1_DISTORTION if lens else (0.0,) * 4)
        self._lighting = None
        self.ground_truth = ground_truth
        self.imu = imu
        step = IMU_RATE_HZ // CAMERA_RATE_HZ
        self.frame_t_ns = ground_truth.t_ns[::step].copy()
        self._photometric_params = photometric
        self._photometric: Photometric | None = None
        self._renderers: dict = {}
        self._memo: OrderedDict = OrderedDict()
        self._poses: dict = {}  # (index, cam) -> T_world_cam
        self._unsaved: dict = {}  # (index, cam) -> frame-cache key of a frame not yet written
        self._frame_cache = None

    @property
    def has_depth(self) -> bool:
        return True

    @property
    def data_version(self) -> str:
        """What else decides the recorded pixels, for feature caches ("" for the easy world,
        whose caches predate it)."""
        if self.appearance.legacy:
            return ""
        from mrsim.data.synth.hall_camera import HALL_CAMERA_VERSION
        from mrsim.data.synth.materials import MATERIALS_VERSION

        return (f"render {RENDER_VERSION}, hall camera {HALL_CAMERA_VERSION}, "
                f"materials {MATERIALS_VERSION}, {self.appearance!r}")

    def camera(self, cam: int) -> PinholeCamera:
        if cam not in (0, 1):
            raise ValueError(f"cam must be 0 or 1, got {cam!r}")
        return self.cam0 if cam == 0 else self.cam1

    def T_world_cam(self, index: int, cam: int = 0) -> np.ndarray:
        key = (int(index), cam)
        T = self._poses.get(key)
        if T is None:
            T = self._poses[key] = self.ground_truth.pose_at(self._t_ns(index)) @ self.camera(
                cam).T_B_C
        return T.copy()

    def image(self, index: int, cam: int = 0) -> np.ndarray:
        """The raw grey frame: from memory, the frame cache, or rendered. A rendered frame is
        written to the frame cache when it leaves memory (or when the sequence goes), unless
        its depth was asked for meanwhile."""
        key = (int(index), cam)
        if key in self._memo:
            self._memo.move_to_end(key)
            return self._memo[key][0]
        cache = self._cache()
        shape = (self.camera(cam).height_px, self.camera(cam).width_px)
        cache_key = self._frame_key(index, cam) if cache.enabled else None
        grey = None if cache_key is None else cache.get(cache_key, shape)
        if grey is not None:
            self._remember(key, grey, None)
            return grey
        grey, _ = self._render_frame(index, cam)
        if cache_key is not None:  # kept when it leaves the memo, unless its depth was asked
            self._unsaved[key] = cache_key
        return grey

    def depth(self, index: int) -> np.ndarray:
        """cam0's depth along the optical axis (float32 metres; NaN where nothing is seen)."""
        key = (int(index), 0)
        # whoever needs the depth renders again next time anyway (depth is not cached), so the
        # grey frame alone would never be read back for it: not worth persisting
        self._unsaved.pop(key, None)
        if key in self._memo and self._memo[key][1] is not None:
            self._memo.move_to_end(key)
            return self._memo[key][1]
        return self._render_frame(index, 0)[1]

    def render(self, T_world_cam: np.ndarray, cam: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Grey uint8 image and depth (float32 metres) seen by ``cam``'s intrinsics from any
        pose. Exposure is nominal and the sensor noise is keyed on the pose itself."""
        T = np.ascontiguousarray(T_world_cam, dtype=np.float64)
        pose_key = int.from_bytes(hashlib.blake2b(T.tobytes(), digest_size=8).digest(), "little")
        return self._draw(T, cam, t_ns=None, noise_key=pose_key)

    def exposure(self, index: int, cam: int = 0):
        """The auto-exposure's choice for a frame (``None`` in the ``easy`` world)."""
        if self.appearance.legacy:
            return None
        t_ns = self._t_ns(index)
        return self._hall_draw(self.T_world_cam(index, cam), cam, t_ns, 0)[2]

    def render_at(self, t_ns: int, cam: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Grey image and depth at any timestamp inside the ground truth (not only frames)."""
        T = self.ground_truth.pose_at(int(t_ns)) @ self.camera(cam).T_B_C
        return self._draw(T, cam, t_ns=int(t_ns), noise_key=0)

    # -- internals --------------------------------------------------------------------------

    def _t_ns(self, index: int) -> int:
        n = len(self.frame_t_ns)
        if not -n <= int(index) < n:
            raise IndexError(f"frame index {index} outside 0..{n - 1}")
        return int(self.frame_t_ns[int(index)])

    def _render_frame(self, index: int, cam: int):
        t_ns = self._t_ns(index)
        grey, depth = self._draw(self.T_world_cam(index, cam), cam, t_ns=t_ns, noise_key=0)
        self._remember((int(index), cam), grey, depth)
        return grey, depth

    def _remember(self, key, grey, depth) -> None:
        self._memo[key] = (grey, depth)
        self._memo.move_to_end(key)
        while len(self._memo) > _MEMO_FRAMES:
            _save_frame(self._frame_cache, self._unsaved, *self._memo.popitem(last=False))

    def _draw(self, T_world_cam, cam: int, t_ns: int | None, noise_key: int):
        if not self.appearance.legacy:
            grey, depth, _ = self._hall_draw(T_world_cam, cam, t_ns, noise_key)
            return grey, depth
        renderer = self._renderer(cam)
        ideal, inv_depth = renderer.render(T_world_cam)
        if self._photometric is None:
            c = self.cam0
            self._photometric = Photometric(c.width_px, c.height_px, self.seed,
                                            self._photometric_params)
        grey = self._photometric.apply(ideal, cam, t_ns, key=noise_key)
        import cv2

        depth = cv2.divide(1.0, inv_depth)  # float32; 1/0 gives inf
        if cv2.minMaxLoc(inv_depth)[0] <= 0:  # a pixel that saw nothing (outside the hall)
            depth[inv_depth <= 0] = np.nan
        return grey, depth

    def _hall_draw(self, T_world_cam, cam: int, t_ns: int | None, noise_key: int):
        """Raw frame, exact undistorted depth and exposure through :class:`HallCamera`."""
        from mrsim.data.synth.lighting import lighting_state

        if self._lighting is None:
            self._lighting = lighting_state(self.name, self.appearance)
        poses_at = None
        if t_ns is not None:
            T_C = self.camera(cam).T_B_C
            gt = self.ground_truth

            def poses_at(dts_s) -> np.ndarray:  # the same poses as one pose_at call each
                t = [int(t_ns + round(dt_s * 1e9)) for dt_s in dts_s]
                return gt.poses_at(t, clamp=True) @ T_C
        stamp = int(t_ns) if t_ns is not None else int(noise_key) ^ (1 << 62)
        return self._renderer(cam).record(
            T_world_cam, self._lighting, t_s=None if t_ns is None else (t_ns - T0_NS) * 1e-9,
            stamp=stamp, poses_at=poses_at)

    def _renderer(self, cam: int):
        if not self.appearance.legacy:
            return self._hall_camera(cam)
        if cam not in self._renderers:
            from mrsim.data.synth.render import Renderer
            from mrsim.data.synth.world import WORLD_SEED, build_world

            self._renderers[cam] = Renderer(build_world(WORLD_SEED), self.camera(cam))
        return self._renderers[cam]

    def _hall_camera(self, cam: int):
        if cam not in self._renderers:
            from mrsim.data.synth.hall_camera import HallCamera
            from mrsim.data.synth.world import WORLD_SEED, build_world

            world = build_world(WORLD_SEED, self.appearance.textures)
            self._renderers[cam] = HallCamera(world, self.camera(cam), self.appearance,
                                              self.seed, cam)
        return self._renderers[cam]

    def _cache(self):
        if self._frame_cache is None:
            from mrsim.data.synth.cache import FrameCache

            self._frame_cache = FrameCache()
            # frames still in the memo, never asked for with their depth: kept at the end
            weakref.finalize(self, _save_unsaved, self._frame_cache, self._memo, self._unsaved)
        return self._frame_cache

    def _frame_key(self, index: int, cam: int) -> dict:
        c = self.camera(cam)
        return {
            "render": RENDER_VERSION, "world": self._renderer(cam).world.key,
            "camera": [c.width_px, c.height_px, c.fu, c.fv, c.cu, c.cv],
            "T_world_cam": [repr(float(v)) for v in self.T_world_cam(index, cam).ravel()],
            "cam": cam, "seed": self.seed, "t_ns": self._t_ns(index),
            "photometric": repr(self._photometric_params),
            **({} if self.appearance.legacy else {"appearance": self.data_version}),
        }


def _save_frame(cache, unsaved: dict, key, entry) -> None:
    """Write a frame leaving the memo to the frame cache if it is still to be kept."""
    cache_key = unsaved.pop(key, None)
    if cache_key is not None:
        cache.put(cache_key, entry[0])


def _save_unsaved(cache, memo: OrderedDict, unsaved: dict) -> None:
    """At the end of a sequence (or of the process): keep the frames still to be kept."""
    from mrsim.errors import MrsimError

    try:
        for key, entry in list(memo.items()):
            _save_frame(cache, unsaved, key, entry)
    except (MrsimError, OSError):  # nothing left to tell it to; the next run renders them
        pass


def _flight_states(name: str, seed: int):
    """(t_ns, positions, R_world_body, velocities, ImuTruth) of a stand-in flight at 200 Hz."""
    from mrsim.data.synth.flight_states import sample_flight

    return sample_flight(name, seed, T0_NS, IMU_RATE_HZ)


def _given_states(trajectory: Trajectory):
    """The same for a given trajectory, resampled at 200 Hz from its first pose."""
    from mrsim.data.synth.imu import finite_difference_truth

    step_ns = 1_000_000_000 // IMU_RATE_HZ
    t_ns = np.arange(trajectory.t_start_ns, trajectory.t_end_ns + 1, step_ns, dtype=np.int64)
    if len(t_ns) < 2 * (IMU_RATE_HZ // CAMERA_RATE_HZ):
        raise DatasetError(
            f"trajectory: covers {trajectory.duration_s:.3f} s, need at least 0.1 s to render along"
        )
    T = trajectory.poses_at(t_ns)
    p, R = T[:, :3, 3], T[:, :3, :3]
    t_s = (t_ns - t_ns[0]) * 1e-9
    return t_ns, p, R, np.gradient(p, t_s, axis=0), finite_difference_truth(t_ns, R, p)


def _trajectory_digest(trajectory: Trajectory) -> str:
    h = hashlib.sha256()
    for a in (trajectory.t_ns, trajectory.positions_xyz, trajectory.quats_xyzw):
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()[:12]


def make_sequence(name: str, seed: int = 0, duration_s: float | None = None,
                  trajectory: Trajectory | None = None,
                  appearance: str | Appearance = DEFAULT_APPEARANCE) -> SyntheticSequence:
    """The synthetic stand-in of EuRoC sequence ``name`` (one of ``KNOWN_SEQUENCES``), or,
    with ``trajectory`` (``T_world_body``, e.g. a real ground truth read from TUM), a sequence
    rendered along that trajectory and labelled ``name``. ``duration_s`` keeps only the first
    seconds (the same frames as the full sequence). ``appearance`` names how the hall looks
    (:data:`APPEARANCE_NAMES`; geometry is the same in all). Deterministic in ``seed``."""
    from mrsim.data.synth.flight_states import IMU_SEED_TAG, flight_arrays
    from mrsim.data.synth.imu import imu_data, synthesize_imu
    from mrsim.data.synth.world import HALL_WORLD_VERSION, WORLD_VERSION

    look = get_appearance(appearance)
    world = WORLD_VERSION if look.legacy else f"{HALL_WORLD_VERSION}-{look.name}"
    if trajectory is None and name not in KNOWN_SEQUENCES:
        raise DatasetError(
            f"unknown synthetic sequence '{name}'{did_you_mean(name, KNOWN_SEQUENCES)} "
            f"(known: {allowed_list(KNOWN_SEQUENCES)})"
        )
    if not str(name).strip():
        raise DatasetError("sequence name must not be empty")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ConfigError(f"seed must be a non-negative integer, got {seed!r}")
    seed = int(seed)
    if duration_s is not None and not (np.isfinite(duration_s) and duration_s > 0):
        raise ConfigError(f"duration_s must be a positive number of seconds, got {duration_s!r}")
    if trajectory is None:
        f = flight_arrays(name, seed, T0_NS, IMU_RATE_HZ)
        t_ns, quats = f["t_ns"], f["quats"]
        imu = imu_data(t_ns.copy(), f["gyro"], f["accel"], IMU_RATE_HZ)
        p, vel, b_g, b_a = f["positions"], f["velocities"], f["b_g"], f["b_a"]
        origin = f"synthetic:{name} (world {world}, seed {seed})"
    else:
        from scipy.spatial.transform import Rotation

        t_ns, p, R, vel, truth = _given_states(trajectory)
        origin = (f"synthetic:{name} (world {world}, seed {seed}, "
                  f"trajectory {_trajectory_digest(trajectory)})")
        rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([seed, IMU_SEED_TAG])))
        imu, b_g, b_a = synthesize_imu(truth, rng, rate_hz=IMU_RATE_HZ)
        quats = Rotation.from_matrix(R).as_quat()
    keep = slice(None)
    if duration_s is not None:
        keep = slice(0, int(np.searchsorted(t_ns, t_ns[0] + round(duration_s * 1e9), "right")))
    gt = Trajectory(t_ns[keep], p[keep], quats[keep], velocities_m_s=vel[keep],
                    gyro_bias_rad_s=b_g[keep], accel_bias_m_s2=b_a[keep])
    imu = ImuData(
        t_ns=imu.t_ns[keep], gyro_rad_s=imu.gyro_rad_s[keep], accel_m_s2=imu.accel_m_s2[keep],
        T_B_S=imu.T_B_S, gyro_noise_density=imu.gyro_noise_density,
        gyro_random_walk=imu.gyro_random_walk, accel_noise_density=imu.accel_noise_density,
        accel_random_walk=imu.accel_random_walk, rate_hz=imu.rate_hz,
    )
    return SyntheticSequence(name, seed, origin, gt, imu, appearance=look)
