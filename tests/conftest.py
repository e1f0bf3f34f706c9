"""Shared fixtures. Real reference data lives in ``../shared/data`` beside the project (or
``$MRSIM_SHARED_DATA``); tests that need it skip with a reason when it is absent."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

try:  # property tests: no per-example time limit (a loaded CI machine is not a failure) and a
    # fixed example sequence, so a run that passes passes again; HYPOTHESIS_PROFILE=explore
    # draws fresh examples.
    from hypothesis import settings

    settings.register_profile("mrsim", deadline=None, derandomize=True, print_blob=True)
    settings.register_profile("explore", deadline=None)
    settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "mrsim"))
except ImportError:  # hypothesis is in the test extra; tests that need it import it themselves
    pass


def shared_data_dir() -> Path:
    env = os.environ.get("MRSIM_SHARED_DATA")
    return Path(env) if env else ROOT.parent / "shared" / "data"


@pytest.fixture(scope="session")
def shared_data() -> Path:
    d = shared_data_dir()
    if not d.is_dir():
        pytest.skip(f"real reference data not found at {d} (set MRSIM_SHARED_DATA)")
    return d


@pytest.fixture(autouse=True)
def _isolated_cache(tmp_path_factory, monkeypatch):
    """Every test session gets its own cache unless MRSIM_CACHE is set explicitly for it."""
    if "MRSIM_TEST_CACHE" in os.environ:
        monkeypatch.setenv("MRSIM_CACHE", os.environ["MRSIM_TEST_CACHE"])
    else:
        monkeypatch.setenv("MRSIM_CACHE", str(tmp_path_factory.getbasetemp() / "mrsim-cache"))
