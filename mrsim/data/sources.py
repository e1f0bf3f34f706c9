"""Open a dataset source from its spec string.

``synthetic:MH_01`` renders the embedded machine hall (:mod:`mrsim.data.synth`, imported only
when asked for); ``euroc:PATH`` or a bare ``PATH`` (relative to ``base_dir``, e.g. the
scenario's folder) opens an EuRoC ASL folder, or a EuRoC-style ROS1/ROS2 bag when ``PATH`` is
one (a ``.bag`` file, a ROS2 bag folder); ``rosbag:PATH`` insists on a bag.
"""

from __future__ import annotations

import dataclasses
import os
import re
from collections.abc import Mapping
from pathlib import Path

from mrsim.data.types import Sequence
from mrsim.errors import ConfigError, DatasetError, allowed_list, did_you_mean

SYNTHETIC = "synthetic"
EUROC = "euroc"
ROSBAG = "rosbag"
_KINDS = (SYNTHETIC, EUROC, ROSBAG)
_KIND_PREFIX = re.compile(r"^([A-Za-z][A-Za-z0-9_-]+):(.*)$")


def synthetic_sequence(name: str, *, seed: int = 0, duration_s: float | None = None,
                       appearance: str | None = None) -> Sequence:
    """The synthetic stand-in of sequence ``name`` seen with ``appearance`` (default: the
    calibrated ``euroc``); an unknown name lists the known ones."""
    try:
        from mrsim.data import synth
    except ModuleNotFoundError as exc:
        if exc.name != "mrsim.data.synth":
            raise
        raise DatasetError(
            "synthetic sequences need mrsim.data.synth, which is not installed"
        ) from None
    known = tuple(synth.KNOWN_SEQUENCES)
    if name not in known:
        raise ConfigError(
            f"unknown synthetic sequence '{name}'{did_you_mean(name, known)} "
            f"(known: {allowed_list(known)})"
        )
    if appearance is None:  # the sequence's own default (``euroc``)
        return synth.make_sequence(name, seed=seed, duration_s=duration_s)
    look = synth.get_appearance(appearance)
    return synth.make_sequence(name, seed=seed, duration_s=duration_s, appearance=look)


def open_source(
    spec: str,
    *,
    base_dir: str | os.PathLike | None = None,
    seed: int = 0,
    ground_truth: str | os.PathLike | None = None,
    appearance: str | None = None,
    calibration: str | os.PathLike | None = None,
    topics: Mapping[str, str | None] | None = None,
) -> Sequence:
    """A :class:`Sequence` from ``synthetic:NAME``, ``euroc:PATH``, ``rosbag:PATH`` or ``PATH``.

    ``ground_truth`` (a TUM or EuRoC-CSV file, relative to ``base_dir``) replaces an ASL
    folder's own ground truth (or a bag's ground-truth topic); ``seed`` drives the synthetic
    world's noise and ``appearance`` picks how it looks (real data looks as it was recorded).
    ``calibration`` (a ``sensor.yaml`` folder) and ``topics`` (role -> topic name, None for
    EuRoC's) apply to bags only.
    """
    spec = str(spec).strip()
    kind, rest = EUROC, spec
    match = _KIND_PREFIX.match(spec)
    if match and match.group(1) in _KINDS:
        kind, rest = match.group(1), match.group(2)
    elif match and not _resolve(spec, base_dir).exists():
        word = match.group(1)
        raise ConfigError(
            f"unknown dataset source kind '{word}' in '{spec}'{did_you_mean(word, _KINDS)} "
            f"(allowed: '{SYNTHETIC}:NAME', '{EUROC}:PATH', '{ROSBAG}:PATH' or a path to an "
            "ASL folder or a rosbag)"
        )
    bag_options = {k: v for k, v in (("calibration", calibration), ("topics", topics)) if v}
    if kind == SYNTHETIC:
        if ground_truth is not None:
            raise ConfigError(f"ground_truth applies to ASL folders only, not to '{spec}'")
        _no_bag_options(bag_options, spec)
        return synthetic_sequence(rest, seed=seed, appearance=appearance)

    if not rest:
        raise ConfigError(f"dataset source '{spec}' names no folder")
    path = _resolve(rest, base_dir)
    if not path.exists():
        what = "rosbag" if kind == ROSBAG or path.suffix == ".bag" else "dataset folder"
        raise DatasetError(f"{what} {path} does not exist (from source '{spec}')")
    gt_path = _resolve(ground_truth, base_dir) if ground_truth is not None else None
    from mrsim.data.rosbag import RosbagSequence, bag_path

    if kind == ROSBAG or bag_path(path) is not None:
        calib = _resolve(calibration, base_dir) if calibration is not None else None
        return RosbagSequence(path, topics=topics, calibration=calib, ground_truth=gt_path)
    _no_bag_options(bag_options, spec)
    from mrsim.data.euroc import EurocSequence

    return EurocSequence(path, ground_truth=gt_path)


def open_robot_source(robot, *, base_dir: str | os.PathLike | None = None, seed: int = 0,
                      appearance: str | None = None) -> Sequence:
    """The sequence of a scenario's robot (a :class:`~mrsim.config.scenario.RobotSpec`):
    its ``source`` with its ``ground_truth``, ``calibration`` and ``topics``."""
    topics = getattr(robot, "topics", None)
    topics = dataclasses.asdict(topics) if dataclasses.is_dataclass(topics) else topics
    return open_source(robot.source, base_dir=base_dir, seed=seed, appearance=appearance,
                       ground_truth=robot.ground_truth or None,
                       calibration=getattr(robot, "calibration", None) or None,
                       topics={k: v for k, v in (topics or {}).items() if v is not None})


def _no_bag_options(options: dict, spec: str) -> None:
    if options:
        names = " and ".join(sorted(options))
        raise ConfigError(f"{names} apply to rosbag sources only, not to '{spec}'")


def _resolve(path: str | os.PathLike, base_dir: str | os.PathLike | None) -> Path:
    path = Path(path).expanduser()
    if base_dir is not None and not path.is_absolute():
        path = Path(base_dir) / path
    return path
