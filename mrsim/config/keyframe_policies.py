"""The keyframe-policy registry: the built-in names and the installed plugins.

Scenario validation asks it which names are allowed; ``mrsim.robot.keyframes`` runs the policies.
It lives here, below both, so that neither imports the other.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

from mrsim.errors import ConfigError, allowed_list, did_you_mean

KEYFRAME_POLICIES = ("rate", "motion", "parallax")
POLICY_GROUP = "mrsim.keyframe_policies"

Policy = Callable[..., object]  # (KeyframeInputs, KeyframeSpec) -> mask; see mrsim.robot.keyframes


class PolicyRegistry:
    """Keyframe-policy plugins by name, with the package each comes from."""

    def __init__(self) -> None:
        self._policies: dict[str, tuple[Policy, str]] = {}
        self._problems: dict[str, str] = {}

    def register(self, name: str, policy: Policy, origin: str) -> None:
        if name in KEYFRAME_POLICIES or name in self._policies:
            raise ConfigError(f"keyframe policy '{name}' is already registered")
        self._policies[name] = (policy, origin)

    def add_problem(self, name: str, problem: str) -> None:
        self._policies.pop(name, None)
        self._problems[name] = problem

    def names(self) -> list[str]:
        return sorted(set(KEYFRAME_POLICIES) | set(self._policies))

    def get(self, name: str) -> tuple[Policy, str]:
        """A plugin policy and its origin (a built-in name or an unknown one raises)."""
        if name in self._problems:
            raise ConfigError(f"keyframes.policy: {self._problems[name]}")
        if name not in self._policies:
            raise ConfigError(f"keyframes.policy: {name!r} is not allowed"
                              f"{did_you_mean(name, self.names())}; allowed: "
                              f"{allowed_list(self.names())}")
        return self._policies[name]

    def check(self, name: str) -> None:
        if name not in KEYFRAME_POLICIES:
            self.get(name)


@functools.lru_cache(maxsize=1)
def default_policies() -> PolicyRegistry:
    """The installed keyframe-policy plugins (entry point group ``mrsim.keyframe_policies``)."""
    from descriptors.plugins import find_entry_points, group_by_name

    registry = PolicyRegistry()
    found, problems = group_by_name(find_entry_points(POLICY_GROUP),
                                    {n: "the built-in policies" for n in KEYFRAME_POLICIES})
    for name, problem in problems.items():
        registry.add_problem(name, f"keyframe policy {problem}")
    for name, entry in found.items():
        try:
            policy = entry.load()
        except Exception as exc:  # noqa: BLE001 - a broken plugin is one line
            registry.add_problem(name, f"keyframe policy plugin '{name}' ({entry.package}): "
                                       f"loading it raised {type(exc).__name__}: {exc}"
                                       .splitlines()[0])
            continue
        if not callable(policy):
            registry.add_problem(name, f"keyframe policy plugin '{name}' ({entry.package}): "
                                       f"the entry point gives {type(policy).__name__}, not a "
                                       f"function")
            continue
        registry.register(name, policy, entry.package)
    return registry
