"""Shared test set-up.

* Tests run against the *installed* package: ``python -m pytest`` puts the repository root on
  sys.path, where ``shimmy_fmu/`` lacks the ``equations`` and ``fmu_build`` sub-packages (they are
  mapped in by setuptools ``package-dir``), so the root is taken off the path here.
* Headless matplotlib.
* ``fmus``: every FMU of the FMU tests, built once per session (tests/fmu_common.py); ``native_fmus``:
  the same with ``runtime="native"``.
"""

import os
import sys

_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path[:] = [p for p in sys.path if os.path.abspath(p or os.curdir) != _ROOT]
os.environ.setdefault("MPLBACKEND", "Agg")

import pytest  # noqa: E402


@pytest.fixture(scope="session")
def fmus(tmp_path_factory):
    from fmu_common import build_all

    return build_all(tmp_path_factory.mktemp("fmus"))


@pytest.fixture(scope="session")
def native_fmus(tmp_path_factory):
    """The native C runtime's FMUs of the same models, kinds and parameters (tests/fmu_common.py)."""
    from fmu_common import build_all_native

    return build_all_native(tmp_path_factory.mktemp("native_fmus"))
