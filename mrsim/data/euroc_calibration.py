"""Calibration for recordings that carry none (EuRoC's rosbags): a ``sensor.yaml`` folder, or
EuRoC's VI-sensor values.

A calibration folder is laid out as an ASL ``mav0`` (the dataset root or its ``mav0``):
``cam0/sensor.yaml`` (required), ``cam1/sensor.yaml`` (required when cam1 is used),
``imu0/sensor.yaml`` (EuRoC's noise values when absent) and, optionally,
``vicon0/sensor.yaml`` whose ``T_BS`` maps a Vicon-tracked pose onto the body. The defaults
are those of EuRoC's own ``sensor.yaml`` files (the same in every sequence): cam0/cam1
pinhole + radial-tangential intrinsics and ``T_BS``, the ADIS16448 noise densities.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mrsim.data.types import PinholeCamera
from mrsim.errors import DatasetError

EUROC_DEFAULTS = "EuRoC VI-sensor defaults"
# EuRoC cam1's intrinsics (fu, fv, cu, cv), from its sensor.yaml (cam0's live in the synth package)
EUROC_CAM1_INTRINSICS = (457.587, 456.134, 379.999, 255.238)


@dataclass(frozen=True)
class Calibration:
    """Cameras and IMU parameters of one recording, and where they came from (``origin``).

    ``imu`` holds :class:`~mrsim.data.types.ImuData` keyword arguments (empty: EuRoC's values);
    ``T_B_tracker`` maps the ground-truth tracker's frame to the body (None: the same frame).
    """

    cam0: PinholeCamera
    cam1: PinholeCamera | None
    origin: str
    imu: dict = field(default_factory=dict)
    T_B_tracker: np.ndarray | None = None


def euroc_defaults() -> Calibration:
    """EuRoC's VI-sensor calibration (every EuRoC sequence ships the same ``sensor.yaml``)."""
    from mrsim.data.synth.appearance import EUROC_CAM0_DISTORTION, EUROC_CAM1_DISTORTION
    from mrsim.data.synth.sequence import T_B_C0, T_B_C1, euroc_camera

    cam0 = euroc_camera(T_B_C0, EUROC_CAM0_DISTORTION)
    fu, fv, cu, cv = EUROC_CAM1_INTRINSICS
    cam1 = PinholeCamera(width_px=cam0.width_px, height_px=cam0.height_px, fu=fu, fv=fv, cu=cu,
                         cv=cv, distortion_model="radial-tangential",
                         distortion=tuple(EUROC_CAM1_DISTORTION), T_B_C=T_B_C1.copy(),
                         rate_hz=cam0.rate_hz)
    return Calibration(cam0, cam1, EUROC_DEFAULTS)


def read_calibration(folder: str | os.PathLike, *, with_cam1: bool = True) -> Calibration:
    """The calibration in ``folder`` (see the module docstring); a missing file is named."""
    from mrsim.data.euroc import (
        _matrix_4x4, camera_from_yaml, imu_params_from_yaml, read_sensor_yaml,
    )

    root = Path(folder)
    if not root.is_dir():
        raise DatasetError(f"calibration folder {root} does not exist (expected a folder with "
                           "cam0/sensor.yaml, as in an EuRoC ASL mav0/)")
    mav0 = root / "mav0" if (root / "mav0").is_dir() else root
    if not (mav0 / "cam0" / "sensor.yaml").is_file():
        raise DatasetError(f"calibration folder {root} has no cam0/sensor.yaml (expected an "
                           "EuRoC ASL folder or its mav0/)")
    cam0 = camera_from_yaml(mav0 / "cam0" / "sensor.yaml")
    cam1 = None
    if with_cam1:
        if not (mav0 / "cam1" / "sensor.yaml").is_file():
            raise DatasetError(f"calibration folder {root} has no cam1/sensor.yaml, but the "
                               "recording has a cam1 topic")
        cam1 = camera_from_yaml(mav0 / "cam1" / "sensor.yaml")
    imu = imu_params_from_yaml(mav0 / "imu0" / "sensor.yaml")
    T_B_tracker = None
    vicon = mav0 / "vicon0" / "sensor.yaml"
    if vicon.is_file():
        data = read_sensor_yaml(vicon)
        if "T_BS" in data:
            T_B_tracker = _matrix_4x4(data, "T_BS", vicon)
    return Calibration(cam0, cam1, str(root), imu, T_B_tracker)
