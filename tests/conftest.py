"""Shared fixtures, and the hypothesis profile used under CI."""

import importlib.util
import os

import numpy as np
import pytest
from hypothesis import settings

# Under CI (CI=true) property-based tests run with a fixed seed so a run is reproducible; locally
# they explore new examples on every run.
settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")


@pytest.fixture
def rng():
    """A seeded generator."""
    return np.random.default_rng(12345)


@pytest.fixture(autouse=True)
def _opensim_without_log_file(request):
    """A test marked ``opensim``: OpenSim quiet, and without its ``opensim.log``. OpenSim opens
    that file in the working directory of its first message, and its tools change to their
    setup file's folder: a test run had left one in the package's own data folder."""
    if request.node.get_closest_marker("opensim") is not None and importlib.util.find_spec(
            "opensim") is not None:
        import opensim

        opensim.Logger.setLevelString("error")
        opensim.Logger.removeFileSink()
