"""Scenarios: what to simulate. YAML -> :class:`Scenario` (validated once, then trusted).

Example (``scenarios/mh123.yaml``)::

    name: mh123
    seed: 0
    descriptor: brief256
    keyframes: {policy: rate, rate_hz: 7}
    network: {uplink: unlimited, downlink: unlimited}
    robots:
      - {name: mh1, source: "synthetic:MH_01"}
      - {name: mh2, source: "synthetic:MH_02"}

Short override names (CLI flags and sweep axes) map onto dotted paths, see :data:`ALIASES`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from mrsim.config.keyframe_policies import KEYFRAME_POLICIES, default_policies
from mrsim.config.schema import build, field_paths, set_dotted, to_dict
from mrsim.decentral.spec import ARCHITECTURES, MeshSpec, check_mesh_names
from mrsim.errors import ConfigError, did_you_mean

SEND_POLICIES = ("fifo", "drop-oldest", "latest-only")
EXCHANGE_STRATEGIES = ("full", "two-stage", "adaptive")
COMPRESSIONS = ("none", "lossless", "quantised")

ALIASES: dict[str, str] = {
    "link": "network.uplink",
    "uplink": "network.uplink",
    "downlink": "network.downlink",
    "keyframe_rate": "keyframes.rate_hz",
    "keyframe-rate": "keyframes.rate_hz",
    "features": "features.extra",
    "window_features": "features.window",
    "send_policy": "send.policy",
    "odometry": "odometry.preset",
    "appearance": "world.appearance",
    "strategy": "exchange.strategy",
    "compression": "exchange.compression",
}


def _f(default, **meta):
    if isinstance(default, (list, dict)) or dataclasses.is_dataclass(default):
        return field(default_factory=lambda: default, metadata=meta)
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class TopicSpec:
    """ROS topics of a rosbag source; unset: EuRoC's (mrsim.data.rosbag.DEFAULT_TOPICS)."""

    cam0: str | None = _f(None, doc="cam0 images (default /cam0/image_raw)")
    cam1: str | None = _f(None, doc="cam1 images (default /cam1/image_raw)")
    imu: str | None = _f(None, doc="IMU (default /imu0)")
    ground_truth: str | None = _f(None, doc="poses (default /leica/position or "
                                  "/vicon/firefly_sbx/firefly_sbx, whichever the bag has)")


@dataclass(frozen=True)
class RobotSpec:
    name: str
    source: str = _f("synthetic:MH_01", doc="'synthetic:MH_01', a path to a EuRoC ASL folder, "
                     "or a EuRoC-style ROS1 .bag / ROS2 bag folder")
    start_offset_s: float = _f(0.0, min=0.0, doc="when the robot starts, after the scenario start")
    ground_truth: str | None = _f(None, doc="optional TUM ground-truth file for a real folder")
    calibration: str | None = _f(None, hash_omit_default=True,
                                 doc="rosbag: sensor.yaml folder (an ASL mav0); default EuRoC's")
    topics: TopicSpec = _f(TopicSpec(), hash_omit_default=True, doc="rosbag: topic names")
    uplink: str | None = _f(None, doc="per-robot uplink spec (default: network.uplink)")
    downlink: str | None = _f(None, doc="per-robot downlink spec (default: network.downlink)")
    duration_s: float | None = _f(None, gt=0.0, doc="replay only the first seconds")

    def validate(self, where: str) -> None:
        if not self.name or not self.name.replace("_", "").replace("-", "").isalnum():
            raise ConfigError(f"{where}.name: {self.name!r} must be letters, digits, '-' or '_'")


@dataclass(frozen=True)
class FeatureSpec:
    window: int = _f(150, min=0, doc="tracked features with 2D + 3D + descriptor")
    extra: int = _f(500, min=0, doc="extra corners with 2D + descriptor")
    min_distance_px: float = _f(10.0, min=0.0, hash_omit_default=True,
                                doc="least distance between two detected corners (smaller: "
                                    "more corners per frame)")
    depth_noise_px: float = _f(0.5, min=0.0, doc="stereo disparity noise; sigma_z = z^2 s / (f b)")
    stereo_baseline_m: float = _f(0.11, gt=0.0)
    max_depth_m: float = _f(20.0, gt=0.0)


@dataclass(frozen=True)
class KeyframeSpec:
    policy: str = _f("rate", doc="rate, motion, parallax, or an installed keyframe-policy plugin")
    rate_hz: float = _f(7.0, gt=0.0)
    min_translation_m: float = _f(0.25, min=0.0, doc="motion policy")
    min_rotation_deg: float = _f(15.0, min=0.0, doc="motion policy")
    min_parallax_px: float = _f(20.0, min=0.0, doc="parallax policy: mean flow of window features")

    def validate(self, where: str) -> None:
        if self.policy not in KEYFRAME_POLICIES:  # plugins (issue 17): names known at run time
            default_policies().check(self.policy)


@dataclass(frozen=True)
class OdometrySpec:
    preset: str = _f("vins-mono")
    scale: float = _f(1.0, min=0.0, doc="multiplies every noise level of the preset")


@dataclass(frozen=True)
class NetworkSpec:
    uplink: str = _f("unlimited", doc="link spec for every robot's uplink")
    downlink: str = _f("unlimited", doc="link spec for every robot's downlink")
    medium: str = _f("per-robot", choices=("per-robot", "shared"),
                     doc="shared: all uplinks contend for one capacity (one cell)")
    scheduling: str = _f("fifo", choices=("fifo", "round-robin"), doc="shared medium scheduling")


@dataclass(frozen=True)
class SendSpec:
    policy: str = _f("latest-only", choices=SEND_POLICIES,
                     doc="what a robot does when the link is slower than the keyframe stream")
    max_backlog: int = _f(1, min=1, doc="messages waiting beside the one on the wire")


@dataclass(frozen=True)
class ServerSpec:
    top_k: int = _f(3, min=1, doc="place-recognition candidates verified per keyframe")
    min_score: float = _f(0.0, min=0.0, doc="lowest BoW score considered")
    min_score_ratio: float = _f(0.5, min=0.0, doc="lowest BoW score relative to the score "
                                "against the robot's previous keyframe (DBoW2's normalisation)")
    min_inliers: int = _f(25, min=4)
    ratio: float = _f(0.8, gt=0.0, max=1.0, doc="descriptor ratio test")
    reproj_px: float = _f(3.0, gt=0.0)
    pnp_method: str = _f("poselib", choices=("ransac", "usac-fast", "poselib"), hash_omit="ransac",
                         doc="robust estimator of loop verification: PoseLib's LO-MSAC (P3P, "
                             "~10x cheaper hypotheses than OpenCV's), OpenCV's classic RANSAC "
                             "(AP3P, 300 iterations; the default until 2026-12-22, so it stays "
                             "out of run ids) or USAC_FAST (SPRT early rejection and local "
                             "optimisation)")
    intra_min_gap_s: float = _f(15.0, min=0.0, doc="intra-robot loops need this time apart")
    loop_cooldown_s: float = _f(1.0, min=0.0, doc="after an accepted loop between two robots "
                                "(or within one), look for the next one this much later")
    robust_kernel: str = _f("cauchy", choices=("cauchy", "huber", "none"))
    outlier_rejection: str = _f("pcm", choices=("pcm", "gnc", "none"))
    optimizer: str = _f("isam2", choices=("isam2", "lm"))
    process_keyframe_s: float = _f(0.02, min=0.0, doc="modelled server time per keyframe")
    process_optimise_s: float = _f(0.05, min=0.0, doc="modelled time per optimisation")
    workers: int = _f(1, min=1, hash_omit_default=True,
                      doc="messages the server processes at once (a server with this many "
                          "cores: each message still costs process_keyframe_s, and an "
                          "optimisation process_optimise_s, of one worker's time)")
    optimise_period_s: float = _f(0.0, min=0.0, hash_omit_default=True,
                                  doc="0: optimise after every keyframe that added an accepted "
                                      "loop; > 0: at most once per this many seconds, taking "
                                      "every loop accepted since (the server keeps processing "
                                      "keyframes meanwhile)")
    drain_s: float = _f(1.0, min=0.0, doc="after the last frame, how long messages in flight "
                        "may still arrive and be processed before the final optimisation")
    verify_budget: int = _f(0, min=0, hash_omit_default=True,
                            doc="loop-closure budget: at most this many candidate verifications "
                                "(two-stage: requested) per verify_budget_period_s per robot "
                                "pair; 0: no budget")
    verify_budget_period_s: float = _f(10.0, gt=0.0, hash_omit_default=True,
                                       doc="the budget's sliding window, server time")
    bow_shortlist_postings: int = _f(0, min=0, hash_omit_default=True,
                                     doc="0: exact place recognition (every posting of the "
                                         "query's words); N: read at most about N postings of "
                                         "the rarest words, then rescore exactly (bounded work "
                                         "per query for large teams; may miss candidates)")


@dataclass(frozen=True)
class WorldSpec:
    appearance: str = _f("euroc", doc="how the synthetic hall looks: easy (world v1), euroc "
                         "(calibrated against real EuRoC frames) or hard; real folders ignore it")

    def validate(self, where: str) -> None:
        from mrsim.data.synth.appearance import get_appearance

        get_appearance(self.appearance, f"{where}.appearance" if where else "appearance")


@dataclass(frozen=True)
class ExchangeSpec:
    """What robots send the server, and how (issue 13). Every field stays out of the config
    hash at its default, so runs made before the section existed keep their ids."""

    strategy: str = _f("full", choices=EXCHANGE_STRATEGIES, hash_omit_default=True,
                       doc="full: every keyframe whole; two-stage: a compact global signature "
                           "first, the full keyframe only when the server requests it; "
                           "adaptive: fewer features / keyframes when the link is slow")
    compression: str = _f("none", choices=COMPRESSIONS, hash_omit_default=True,
                          doc="none; lossless (zstd over byte-shuffled arrays); quantised "
                              "(fixed-point keypoints and 3D points, then lossless)")
    global_words: int = _f(64, min=1, hash_omit_default=True,
                           doc="two-stage: BoW words (the heaviest) in a global signature")
    keyframe_memory: int = _f(600, min=1, hash_omit_default=True,
                              doc="two-stage: full keyframes a robot keeps to answer requests "
                                  "(the newest; ~28 kB each with brief256)")
    answer_backlog: int = _f(8, min=1, hash_omit_default=True,
                             doc="two-stage: answers waiting beside the one on the wire (the "
                                 "oldest is dropped beyond)")
    request_per_kind: int = _f(1, min=1, hash_omit_default=True,
                               doc="two-stage: candidates requested per query and loop kind "
                                   "(intra, inter), best first (full verifies at most one loop "
                                   "per kind too)")
    pending_per_pair: int = _f(1, min=1, hash_omit_default=True,
                               doc="two-stage: queries of one robot pair waiting for answers at "
                                   "once; more candidates of the pair are not requested (the "
                                   "request-answer loop clocks itself on the link)")
    request_timeout_s: float = _f(10.0, gt=0.0, hash_omit_default=True,
                                  doc="two-stage: the server verifies what has arrived this "
                                      "long after its request and forgets the rest")
    latency_target_s: float = _f(1.0, gt=0.0, hash_omit_default=True,
                                 doc="adaptive: keep keyframe delivery latency under this")
    min_feature_fraction: float = _f(0.25, gt=0.0, max=1.0, hash_omit_default=True,
                                     doc="adaptive: fewest features sent, as a fraction of "
                                         "features.window + features.extra")


LEGACY_APPEARANCE = "easy"  # the world every run made before world.appearance existed


@dataclass(frozen=True)
class Scenario:
    name: str
    robots: tuple[RobotSpec, ...]
    seed: int = _f(0, min=0)
    descriptor: str = _f("brief256")
    data_seed: int = _f(0, min=0, doc="seed of the synthetic world (the dataset), not of the noise")
    features: FeatureSpec = _f(FeatureSpec())
    keyframes: KeyframeSpec = _f(KeyframeSpec())
    odometry: OdometrySpec = _f(OdometrySpec())
    network: NetworkSpec = _f(NetworkSpec())
    send: SendSpec = _f(SendSpec())
    server: ServerSpec = _f(ServerSpec())
    world: WorldSpec = _f(WorldSpec())
    exchange: ExchangeSpec = _f(ExchangeSpec(), hash_omit_default=True)
    architecture: str = _f("centralised", choices=ARCHITECTURES, hash_omit_default=True,
                           doc="centralised: one server; decentralised: robots over a mesh")
    mesh: MeshSpec = _f(MeshSpec(), hash_omit_default=True)
    duration_s: float | None = _f(None, gt=0.0, doc="stop the simulation after this time")
    base_dir: str = field(default=".", repr=False, compare=False)

    def validate(self, where: str) -> None:
        if not self.robots:
            raise ConfigError("robots: a scenario needs at least one robot")
        names = [r.name for r in self.robots]
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise ConfigError(f"robots: duplicate robot name {sorted(dup)[0]!r}")
        _check_links(self)
        _check_names(self)
        check_mesh_names(self.mesh, names)
        if self.architecture == "decentralised" and self.server.workers != 1:
            raise ConfigError(f"server.workers: {self.server.workers} workers model the central "
                              "server's cores; a decentralised team has no central server, so "
                              "only 1 (the default) is allowed with architecture: decentralised")

    def to_dict(self) -> dict:
        return to_dict(self)

    def config_hash(self) -> str:
        """Hash of the resolved configuration (what decides the results). ``world`` counts
        only where it changes the data: not for real folders, and not for the ``easy`` world
        every run was made in before the field existed (those runs keep their ids)."""
        data = to_dict(self, for_hash=True)
        if self.world.appearance == LEGACY_APPEARANCE or not self.uses_synthetic_world:
            data.pop("world")
        if self.architecture == "centralised":  # the mesh changes nothing then
            data.pop("mesh", None)
        blob = json.dumps(data, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(blob.encode()).hexdigest()[:16]

    @property
    def uses_synthetic_world(self) -> bool:
        return any(str(r.source).strip().startswith("synthetic:") for r in self.robots)

    def robot_uplink(self, robot: RobotSpec) -> str:
        return robot.uplink or self.network.uplink

    def robot_downlink(self, robot: RobotSpec) -> str:
        return robot.downlink or self.network.downlink


def _check_links(sc: Scenario) -> None:
    from netmodels import parse_link
    from netmodels.errors import NetmodelsError

    checks = [("network.uplink", sc.network.uplink,
               [r.name for r in sc.robots if r.uplink is None]),
              ("network.downlink", sc.network.downlink,
               [r.name for r in sc.robots if r.downlink is None])]
    for i, r in enumerate(sc.robots):
        checks += [(f"robots[{i}].uplink", r.uplink, [r.name]),
                   (f"robots[{i}].downlink", r.downlink, [r.name])]
    for where, text, users in checks:
        if text is None:
            continue
        try:
            spec = parse_link(text)
        except NetmodelsError as exc:
            raise ConfigError(f"{where}: {exc}") from None
        if spec.rendezvous_path is not None:
            _check_rendezvous(sc, where, spec.rendezvous_path, users)


def _check_rendezvous(sc: Scenario, where: str, path: str, users: list[str]) -> None:
    """Every robot of a rendezvous file is one of the scenario's, and every robot on the link
    has windows in it (one line naming the file and the row)."""
    from netmodels.contact import load_contact_file

    table = load_contact_file(path)  # already parsed once: its format is valid
    names = [r.name for r in sc.robots]
    for node, row in sorted(table.first_row.items(), key=lambda x: x[1]):
        if node not in names:
            raise ConfigError(f"{where}: {path}: row {row}: unknown robot {node!r}"
                              f"{did_you_mean(node, names)}; robots: {', '.join(names)}")
    for name in users:
        if name not in table.windows:
            raise ConfigError(f"{where}: {path}: no contact windows for robot {name!r} (its "
                              f"link would never be up); robots in the file: "
                              f"{', '.join(sorted(table.windows))}")


def _check_names(sc: Scenario) -> None:
    from descriptors import default_registry
    from descriptors.errors import DescriptorError

    try:
        default_registry().info(sc.descriptor)
    except DescriptorError as exc:
        raise ConfigError(f"descriptor: {exc}") from None
    from mrsim.robot.odometry import OdometryModel

    try:
        OdometryModel.preset(sc.odometry.preset)
    except ConfigError as exc:
        raise ConfigError(f"odometry.preset: {exc}") from None


def settable_keys() -> list[str]:
    return sorted(set(field_paths(Scenario)) | set(ALIASES)) 


def resolve_key(key: str) -> str:
    """Map a short name or dotted path onto a dotted scenario path, or raise with a suggestion."""
    dotted = ALIASES.get(key, key)
    known = set(field_paths(Scenario))
    head = dotted.split(".")
    if dotted in known or (head[0] == "robots" and len(head) >= 2):
        return dotted
    raise ConfigError(
        f"unknown scenario key '{key}'{did_you_mean(key, sorted(known | set(ALIASES)))}"
    )


def parse_value(text: str) -> Any:
    """A ``--set key=value`` value: YAML scalar syntax (numbers, true/false, null, text)."""
    import yaml

    try:
        return yaml.safe_load(text)
    except yaml.YAMLError:
        return text


def read_yaml_mapping(path: str | Path, kind: str = "scenario") -> dict:
    """A YAML file that must hold a mapping; every problem is one ConfigError naming the file."""
    import yaml

    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"{kind} file not found: {p}")
    try:
        data = yaml.safe_load(p.read_text())
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = f" line {mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError(f"{p}:{line}: invalid YAML: {problem}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{p}: cannot read: {exc}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{p}: a {kind} must be a YAML mapping, got {type(data).__name__}")
    return data


def load_scenario_dict(path: str | Path) -> dict:
    return read_yaml_mapping(path, "scenario")


def scenario_from_dict(
    data: dict, overrides: Mapping[str, Any] | None = None, *, base_dir: str | Path = ".",
    origin: str = "scenario",
) -> Scenario:
    data = json.loads(json.dumps(data))  # deep copy of plain data
    for key, value in (overrides or {}).items():
        set_dotted(data, resolve_key(key), value)
    data.setdefault("name", origin)
    data.pop("base_dir", None)
    try:
        sc = build(Scenario, data)
    except ConfigError as exc:
        raise ConfigError(f"{origin}: {exc}") from None
    return dataclasses.replace(sc, base_dir=str(Path(base_dir).resolve()))


def load_scenario(path: str | Path, overrides: Mapping[str, Any] | None = None) -> Scenario:
    """Load and validate a scenario file; ``overrides`` maps short names/dotted paths to values."""
    p = Path(path)
    data = load_scenario_dict(p)
    data.setdefault("name", p.stem)
    return scenario_from_dict(data, overrides, base_dir=p.parent, origin=p.name)
