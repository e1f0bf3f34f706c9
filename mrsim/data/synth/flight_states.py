"""A stand-in flight's sampled states at 200 Hz, computed once and kept in the disk cache.

Sampling a flight plan's splines (position, yaw, wobble), its rotations, body rates and
specific force, and drawing its IMU noise cost about 0.15 s per sequence and pull in
``scipy.interpolate``; every run of a sequence draws exactly the same arrays (they depend only
on the sequence's name and seed), so a warm run reads them back from the content-addressed
cache (:class:`mrsim.cache.ArrayCache`, namespace ``flights``: verified on read, written
atomically). The key carries the name, the seed, the flight plan, a digest of the code that
computes the arrays (this module, :mod:`~mrsim.data.synth.trajectories` and
:mod:`~mrsim.data.synth.imu`) and the numpy / scipy versions, so changed code never reads old
arrays. A cache that cannot be written only means the arrays are computed again next time.
"""

from __future__ import annotations

import hashlib
from functools import lru_cache
from pathlib import Path

import numpy as np

from mrsim.data.synth.trajectories import PLANS, SmoothFlight

FLIGHT_STATES_VERSION = 1
IMU_SEED_TAG = 0x1AA  # the IMU noise stream's SeedSequence tag, next to the sequence's seed
_CODE_FILES = ("flight_states.py", "trajectories.py", "imu.py")


def flight_arrays(name: str, seed: int, t0_ns: int, rate_hz: int) -> dict[str, np.ndarray]:
    """The full-length flight ``name`` (seed ``seed``) sampled at ``rate_hz`` from ``t0_ns``:
    ``t_ns``, ``positions``, ``quats`` (xyzw), ``velocities``, the true biases ``b_g`` and
    ``b_a``, and the IMU's ``gyro`` and ``accel`` readings (fresh, writable arrays)."""
    from mrsim.cache import ArrayCache, CacheError

    key = _key(name, seed, t0_ns, rate_hz)
    cache = ArrayCache("flights")
    hit = cache.get(key)
    if hit is not None:
        return hit
    arrays = compute_flight_arrays(name, seed, t0_ns, rate_hz)
    try:
        cache.put(key, arrays)
    except CacheError:  # nothing lost: computed again next time
        pass
    return arrays


def compute_flight_arrays(name: str, seed: int, t0_ns: int, rate_hz: int) -> dict[str, np.ndarray]:
    """:func:`flight_arrays` without the cache."""
    from scipy.spatial.transform import Rotation

    from mrsim.data.synth.imu import synthesize_imu

    t_ns, p, R, vel, truth = sample_flight(name, seed, t0_ns, rate_hz)
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([int(seed), IMU_SEED_TAG])))
    imu, b_g, b_a = synthesize_imu(truth, rng, rate_hz=rate_hz)
    return {"t_ns": t_ns, "positions": p, "quats": Rotation.from_matrix(R).as_quat(),
            "velocities": vel, "b_g": b_g, "b_a": b_a, "gyro": imu.gyro_rad_s,
            "accel": imu.accel_m_s2}


def sample_flight(name: str, seed: int, t0_ns: int, rate_hz: int):
    """(t_ns, positions, R_world_body, velocities, noise-free ImuTruth) of a stand-in flight."""
    from mrsim.data.synth.imu import ImuTruth, specific_force

    flight = SmoothFlight(PLANS[name], seed)
    n = int(np.floor(flight.duration_s * rate_hz + 1e-9)) + 1
    step_ns = 1_000_000_000 // rate_hz
    t_ns = t0_ns + np.arange(n, dtype=np.int64) * step_ns
    t_s = np.arange(n) * (step_ns * 1e-9)
    R = flight.rotation(t_s)
    truth = ImuTruth(t_ns, flight.body_rate(t_s), specific_force(R, flight.acceleration(t_s)))
    return t_ns, flight.position(t_s), R, flight.velocity(t_s), truth


def _key(name: str, seed: int, t0_ns: int, rate_hz: int) -> dict:
    from importlib.metadata import version

    return {"v": FLIGHT_STATES_VERSION, "name": name, "seed": int(seed), "t0_ns": int(t0_ns),
            "rate_hz": int(rate_hz), "plan": repr(PLANS[name]), "code": code_token(),
            "numpy": np.__version__, "scipy": version("scipy")}


@lru_cache(maxsize=1)
def code_token() -> str:
    """Digest of the source files that decide the arrays."""
    here = Path(__file__).parent
    h = hashlib.sha256()
    for name in _CODE_FILES:
        h.update((here / name).read_bytes())
    return h.hexdigest()[:16]
