"""The Python route into mrsim (what ``mrsim run`` and ``mrsim sweep`` call), for scripts and
notebooks. Import it as ``import mrsim``: the package exports these names lazily.

Example::

    import mrsim

    sc = mrsim.load_scenario("scenarios/tiny.yaml", {"link": "128kbps"})
    result = mrsim.run_scenario(sc, "runs/tiny-128k")
    print(result.summary.ate_rmse_m_joint, result.summary.robots[0].uplink_kbps)

    report = mrsim.sweep("scenarios/tiny.yaml", {"link": ["64kbps", "unlimited"]}, "runs/bw")
    table = mrsim.read_results("runs/bw")  # pandas DataFrame, one row per run
"""

from __future__ import annotations

import io
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any


def load_scenario(source: str | os.PathLike | Mapping[str, Any],
                  overrides: Mapping[str, Any] | None = None, *,
                  base_dir: str | os.PathLike | None = None):
    """A validated :class:`~mrsim.config.scenario.Scenario` from a YAML file or a dict.

    ``overrides`` maps short names (``link``, ``descriptor``, ``keyframe_rate``, ``seed``;
    see :data:`mrsim.config.scenario.ALIASES`) or dotted paths (``server.min_inliers``) to
    values, as ``mrsim run --set`` does. Relative paths inside a dict (real EuRoC folders,
    ground-truth files) are resolved against ``base_dir`` (default: the current folder; for a
    file, the file's folder). A bad value raises :class:`~mrsim.errors.ConfigError` naming the
    field, the value and what is allowed.
    """
    from mrsim.config import scenario as config

    if isinstance(source, Mapping):
        return config.scenario_from_dict(dict(source), overrides,
                                         base_dir=Path(base_dir or "."), origin="scenario")
    if base_dir is not None:
        raise TypeError("base_dir is for a scenario given as a dict; a file's paths are "
                        "relative to its own folder")
    return config.load_scenario(source, overrides)


def run_scenario(scenario, out_dir: str | os.PathLike | None = None, *, quiet: bool = True,
                 workers: int | None = None):
    """Run one scenario; see :func:`mrsim.runner.run_scenario`. ``scenario`` may also be a
    path or a dict (loaded with :func:`load_scenario`). Returns a
    :class:`~mrsim.results.RunResult`."""
    from mrsim.runner import run_scenario as run

    if isinstance(scenario, (str, os.PathLike, Mapping)):
        scenario = load_scenario(scenario)
    return run(scenario, out_dir, quiet=quiet, workers=workers)


def sweep(base: str | os.PathLike, axes: Mapping[str, Sequence[Any]],
          out_dir: str | os.PathLike, *, fixed: Mapping[str, Any] | None = None,
          runs: Sequence[Mapping[str, Any]] = (), workers: int | None = 1,
          quiet: bool = True, force: bool = False):
    """Run the grid ``axes`` (key -> values; the last varies fastest) over the scenario file
    ``base`` into ``out_dir``, as ``mrsim sweep`` does with a sweep file: ``fixed`` are
    overrides for every run, ``runs`` explicit points crossed with the grid. Finished runs in
    ``out_dir`` are kept and not run again. Returns the
    :class:`~mrsim.experiments.executor.SweepReport`; :func:`read_results` gives the table.
    """
    from mrsim.experiments.executor import run_sweep
    from mrsim.experiments.sweep import plan_sweep, sweep_from_dict

    definition = {"name": Path(out_dir).name, "base": str(Path(base).resolve()),
                  "set": dict(fixed or {}), "axes": {k: list(v) for k, v in axes.items()},
                  "runs": [dict(r) for r in runs]}
    plan = plan_sweep(sweep_from_dict(definition, origin="sweep"))
    return run_sweep(plan, out_dir, workers=workers, force=force,
                     progress=io.StringIO() if quiet else None)
