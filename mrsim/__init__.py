"""mrsim: a discrete-event simulator and network emulator for multi-robot visual SLAM.

From Python::

    import mrsim

    result = mrsim.run_scenario(mrsim.load_scenario("scenarios/tiny.yaml"), "runs/tiny")
    print(mrsim.summary_table(result.summary))

The public names are listed once, in :data:`PUBLIC` (name -> module, what it is); they are
imported lazily on first use (PEP 562), so ``import mrsim`` and ``mrsim --help`` stay instant
and pull in neither torch, gtsam nor OpenCV.
"""

from __future__ import annotations

import importlib

from mrsim.errors import ConfigError, DatasetError, MrsimError

__version__ = "0.1.0"

PUBLIC: dict[str, tuple[str, str]] = {
    # running
    "load_scenario": ("mrsim.api", "a validated Scenario from a YAML file or a dict"),
    "run_scenario": ("mrsim.api", "run one scenario -> RunResult (files with out_dir)"),
    "sweep": ("mrsim.api", "run a grid of overrides over a scenario into a results folder"),
    "Scenario": ("mrsim.config.scenario", "the validated scenario (frozen dataclasses)"),
    # results
    "RunResult": ("mrsim.results", "what run_scenario returns"),
    "RunSummary": ("mrsim.results", "summary.json as a typed record"),
    "RobotSummary": ("mrsim.results", "one robot's figures"),
    "Loop": ("mrsim.results", "one verified loop candidate (a row of loops.csv)"),
    "Trajectories": ("mrsim.results", "one robot's gt/odom/online/final poses"),
    "read_summary": ("mrsim.results", "a run folder's summary.json -> RunSummary"),
    "summary_table": ("mrsim.outputs", "the text table `mrsim run` prints"),
    "read_results": ("mrsim.experiments.store", "a sweep folder's results.csv -> DataFrame"),
    "write_figures": ("mrsim.experiments.plots", "a sweep's figures (PNG, SVG)"),
    "write_report": ("mrsim.experiments.report", "a run folder's report.html"),
    # errors (imported eagerly: they are tiny)
    "MrsimError": ("mrsim.errors", "root of user errors (one line, exit status 1)"),
    "ConfigError": ("mrsim.errors", "a scenario, sweep or option value that is not allowed"),
    "DatasetError": ("mrsim.errors", "a dataset file or folder that cannot be read"),
}

__all__ = [*PUBLIC, "__version__"]


def __getattr__(name: str):
    if name not in PUBLIC:
        raise AttributeError(f"module 'mrsim' has no attribute {name!r}")
    value = getattr(importlib.import_module(PUBLIC[name][0]), name)
    globals()[name] = value  # later lookups skip __getattr__
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
