"""What a sweep worker runs, shared by every backend: a run's task, its outcome, and
:func:`execute`, which runs one task into a folder and never raises for a failing run.

:mod:`mrsim.experiments.executor` (local workers, the sweep loop) and
:mod:`mrsim.experiments.dask_backend` (a Dask cluster) both build on this module; neither
imports the other at module level.
"""

from __future__ import annotations

import os
import platform
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mrsim.errors import MrsimError
from mrsim.experiments.store import ERROR, RECORD, SUMMARY, write_json
from mrsim.experiments.sweep import Pairs

Runner = Callable[[Any, Path], dict]  # (scenario, out_dir) -> summary; writes the run's files
Assets = Callable[[Any], dict]  # scenario -> digests of the data files its results depend on


_SOURCES: list = []  # this worker process's SourceMemo, made by its first run


def worker_sources():
    """This process's :class:`~mrsim.source_memo.SourceMemo`: the sequences and feature
    stores a sweep worker keeps from one run to the next (results are identical)."""
    if not _SOURCES:
        from mrsim.source_memo import SourceMemo

        _SOURCES.append(SourceMemo())
    return _SOURCES[0]


def scenario_runner(scenario: Any, out_dir: Path) -> dict:
    """The real runner: one simulation (:func:`mrsim.runner.run_scenario`), reusing the
    sequences and features this worker opened for earlier runs (:func:`worker_sources`)."""
    from mrsim.runner import run_scenario

    return run_scenario(scenario, out_dir, quiet=True, sources=worker_sources()).summary.to_dict()


def scenario_assets(scenario: Any) -> dict:
    """Digests of the shipped data a run reads besides its configuration: the descriptor's
    vocabulary and (CNN descriptors) its weights. A finished run is reused only while these
    are unchanged, so rebuilding a vocabulary or retraining a network re-runs its runs."""
    from mrsim.robot.features import weights_token
    from mrsim.server.bow.loading import vocabulary_token

    name = scenario.descriptor
    return {"vocabulary": vocabulary_token(name), "weights": weights_token(name)}


def assets_by_descriptor(assets: Assets) -> Assets:
    seen: dict[str, dict] = {}

    def lookup(scenario: Any) -> dict:
        key = scenario.descriptor
        if key not in seen:
            seen[key] = dict(assets(scenario))
        return seen[key]

    return lookup


@dataclass(frozen=True)
class RunTask:
    run_id: str
    point: Pairs
    label: str
    scenario: Any
    assets: dict | None = None  # recorded in run.json; see scenario_assets
    project: str | None = None  # the client's project_version(); a worker's must be the same


@dataclass(frozen=True)
class RunOutcome:
    run_id: str
    ok: bool
    wall_s: float
    error: str = ""  # one line; the traceback is in error.txt
    stage: str | None = None  # where the files are (local workers)
    archive: bytes | None = None  # the files as a tar (remote workers)


def execute(task: RunTask, runner: Runner, stage: Path) -> RunOutcome:
    """Run one task into ``stage``; a failing run is reported, never raised."""
    from mrsim.experiments.version import project_version

    t0 = time.perf_counter()
    record = {
        "run": task.run_id, "point": dict(task.point), "label": task.label,
        "scenario": task.scenario.to_dict(), "host": platform.node(), "pid": os.getpid(),
        "assets": task.assets, "project": project_version(),
    }
    try:
        if task.project is not None and task.project != record["project"]:
            raise MrsimError(
                f"this worker ({platform.node()}) runs mrsim {record['project']}, the sweep "
                f"was started with mrsim {task.project}; install the same code on every worker"
            )
        if runner is scenario_runner and task.assets is not None:
            _check_assets(task)
        summary = runner(task.scenario, stage)
    except Exception as exc:  # noqa: BLE001 - a failed run is data; the sweep goes on
        wall_s = time.perf_counter() - t0
        line = f"{type(exc).__name__}: {exc}".splitlines()[0]
        (stage / ERROR).write_text(f"{line}\n\n{traceback.format_exc()}")
        write_json(stage / RECORD, {**record, "wall_s": wall_s, "error": line})
        return RunOutcome(task.run_id, False, wall_s, error=line, stage=str(stage))
    wall_s = time.perf_counter() - t0
    write_json(stage / RECORD, {**record, "wall_s": wall_s})
    if not (stage / SUMMARY).is_file():
        write_json(stage / SUMMARY, summary)
    return RunOutcome(task.run_id, True, wall_s, stage=str(stage))


def _check_assets(task: RunTask) -> None:
    """The worker reads the vocabulary and weights the sweep expects (a cluster worker with
    another checkout, or a vocabulary rebuilt during the sweep, would record wrong results)."""
    here = scenario_assets(task.scenario)
    if here != task.assets:
        raise MrsimError(
            f"descriptor '{task.scenario.descriptor}': this worker ({platform.node()}) has "
            f"assets {here}, the sweep expects {task.assets}; give every worker the same "
            "vocabularies and weights"
        )


class Lost(Exception):
    """The backend lost a task without running it to an end (a lost scheduler connection):
    submit it again."""
