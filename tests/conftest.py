"""Shared test set-up.

* Tests run against the *installed* package: ``python -m pytest`` puts the repository root on
  sys.path, where ``shimmy_fmu/`` lacks the ``equations`` and ``fmu_build`` sub-packages (they are
  mapped in by setuptools ``package-dir``), so the root is taken off the path here.
* Headless matplotlib; one BLAS/LAPACK thread per process (the workers fill the cores; see below).
* ``fmus``: every FMU of the FMU tests, built once per test run (tests/fmu_common.py); ``native_fmus``:
  the same with ``runtime="native"``.  Under pytest-xdist the workers share the builds: each FMU is
  built by the first worker that takes its lock, into the run's common temporary folder, and the
  others read its build result from there (JSON), so no FMU is built twice and the workers split
  the building between them.
"""

import fcntl
import json
import os
import subprocess
import sys
from pathlib import Path

_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path[:] = [p for p in sys.path if os.path.abspath(p or os.curdir) != _ROOT]
os.environ.setdefault("MPLBACKEND", "Agg")
# One BLAS/LAPACK thread per process.  pytest-xdist runs a worker per core, so a thread pool in each worker (and
# in each FMU, CLI or fuzz subprocess it starts) oversubscribes the cores: OpenBLAS's threads wait for each other
# on a busy core.  Measured on the 2-core machine, the other core busy: numpy.linalg.eigvals of a 363 x 363
# matrix (the string tyre's pseudospectral check) 638 ms wall / 468 ms CPU per call with OpenBLAS's default
# threads, 56 ms / 54 ms with one; tests/test_string_tyre.py alone 55.6 s wall, 1 thread: 13.5 s.  Set here,
# before anything imports numpy, so that the workers and their subprocesses inherit it; a value set before
# the run is kept.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import pytest  # noqa: E402


def pytest_configure(config):
    """Once per run (in pytest-xdist's controller, or the single process): with no Numba machine code of the
    certified DDE pass yet (a fresh install), start its compilation now, at normal priority, in the one
    background process the package runs for it (shimmy_fmu.analysis.dde._jit: a lock file beside the cache,
    so no test starts a second one, and the tests that ask for it eagerly wait for it instead of compiling
    it again)."""
    if hasattr(config, "workerinput"):
        return
    try:
        from shimmy_fmu.analysis.dde import _jit
        if _jit.AVAILABLE and _jit.mode() != "off" and not _jit.ready():
            _jit.start_background_compilation(nice=0)
    except Exception:   # noqa: BLE001 - an optimisation of the run's time only: the tests compile it otherwise
        pass
    # the tests (the workers and the processes they start inherit this) wait for that compilation at their
    # first certified spectrum instead of running the same method in numpy meanwhile (~8x the CPU per point:
    # with two workers and the compiler on two cores, that work only slowed the others); a test that sets
    # SHIMMY_FMU_JIT itself keeps its own, and the numpy method has its own tests (test_dde_certified.py)
    os.environ.setdefault("SHIMMY_FMU_JIT", "eager")


def _shared_builds(tmp_path_factory, name: str, builds: dict) -> dict:
    """``{key: build(out)}`` for the whole run: under xdist one folder for all workers (the parent of
    each worker's base temp), a lock file per FMU; a worker builds what nobody has taken yet, then
    waits for the rest (results as :class:`~shimmy_fmu.fmu_build.BuildResult`, read back from JSON)."""
    from shimmy_fmu.fmu_build import BuildResult

    base = tmp_path_factory.getbasetemp()
    root = (base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base) / f"shared_{name}"
    root.mkdir(parents=True, exist_ok=True)

    def done(key: str):
        f = root / f"{key}.json"
        if not f.exists():
            return None
        d = json.loads(f.read_text())
        return BuildResult(Path(d["fmu"]), d["model"], d["kind"], d["model_identifier"], d["compiled"],
                           d["compiler"], d["notes"], d["guid"], d["build_tag"], d["parameters"])

    def build(key: str, blocking: bool):
        with open(root / f"{key}.lock", "w") as lock:
            try:
                fcntl.flock(lock, fcntl.LOCK_EX | (0 if blocking else fcntl.LOCK_NB))
            except BlockingIOError:          # another worker is building it
                return None
            r = done(key)
            if r is None:
                r = builds[key](root / key)
                tmp = root / f"{key}.json.tmp"
                tmp.write_text(json.dumps(r.to_dict()))
                tmp.replace(root / f"{key}.json")
            return r

    out = {}
    for key in builds:                       # first pass: build what is free
        out[key] = done(key) or build(key, blocking=False)
    for key in builds:                       # then wait for what the other worker is building
        if out[key] is None:
            out[key] = build(key, blocking=True)
    return out


@pytest.fixture(scope="session")
def fmus(tmp_path_factory):
    from fmu_common import BUILDS

    return _shared_builds(tmp_path_factory, "fmus", BUILDS)


@pytest.fixture(scope="session")
def native_fmus(tmp_path_factory):
    """The native C runtime's FMUs of the same models, kinds and parameters (tests/fmu_common.py)."""
    from fmu_common import NATIVE_BUILDS

    return _shared_builds(tmp_path_factory, "native_fmus", NATIVE_BUILDS)


@pytest.fixture(scope="session")
def fmi3_fmus(tmp_path_factory):
    """The FMI 3.0 co-simulation FMUs of tests/fmu_common.py ``FMI3_BUILDS`` (test_fmi3, test_fmu_fuzz3)."""
    from fmu_common import FMI3_BUILDS

    return _shared_builds(tmp_path_factory, "fmi3_fmus", FMI3_BUILDS)


@pytest.fixture(scope="session", autouse=True)
def symbolic_cache(tmp_path_factory):
    """The reports' symbolic derivations (report/stability_report/symcache.py) go to one folder of this run,
    shared by the xdist workers: a report derives what no earlier test of the run derived, and no test
    reads a derivation left in the user's ~/.cache by an earlier version of the code.  A test that sets
    SHIMMY_FMU_SYMBOLIC_CACHE itself (monkeypatch) keeps its own folder."""
    base = tmp_path_factory.getbasetemp()
    root = (base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base) / "shared_symcache"
    root.mkdir(parents=True, exist_ok=True)
    before = os.environ.get("SHIMMY_FMU_SYMBOLIC_CACHE")
    os.environ["SHIMMY_FMU_SYMBOLIC_CACHE"] = str(root)
    yield root
    if before is None:
        os.environ.pop("SHIMMY_FMU_SYMBOLIC_CACHE", None)
    else:
        os.environ["SHIMMY_FMU_SYMBOLIC_CACHE"] = before


@pytest.fixture(scope="session", autouse=True)
def compile_cache(tmp_path_factory):
    """``$SHIMMY_FMU_CACHE`` (the FMU builds' objects, fmu_build/objcache.py; the in-process integrator's
    libraries; the FMUs the scenario harness builds) in one folder of this run, shared by the xdist workers
    and the subprocesses they start: every run builds from scratch, as on a fresh machine, and leaves nothing
    in the user's ~/.cache.  A SHIMMY_FMU_CACHE set before the run (benchmarks/bench_first_minutes.py sets a
    fresh one) is kept."""
    if os.environ.get("SHIMMY_FMU_CACHE"):
        yield Path(os.environ["SHIMMY_FMU_CACHE"])
        return
    base = tmp_path_factory.getbasetemp()
    root = (base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base) / "shimmy-fmu-cache"
    root.mkdir(parents=True, exist_ok=True)
    os.environ["SHIMMY_FMU_CACHE"] = str(root)
    yield root
    os.environ.pop("SHIMMY_FMU_CACHE", None)


@pytest.fixture(scope="session", autouse=True)
def run_temporary_folder(tmp_path_factory):
    """Every temporary file of the run (tempfile's default folder, $TMPDIR of the subprocesses) goes to one
    folder of the run, shared by the xdist workers, inside pytest's base temporary folder, which pytest
    prunes (it keeps the last three runs).  Without it the FMUs that fmpy extracts in the tests (its
    ``extract`` makes a folder in the system's temporary folder that nobody removes) stayed in /tmp after
    every run: 94,000 folders, 68 GB on the development machine, until the disk was full.  One folder
    for all workers, so that a test looking for build paths in FMUs (``tempfile.gettempdir()``) sees the
    folder every worker built in."""
    import tempfile

    base = tmp_path_factory.getbasetemp()
    root = (base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base) / "tmp"
    root.mkdir(parents=True, exist_ok=True)
    before_env, before_dir = os.environ.get("TMPDIR"), tempfile.tempdir
    os.environ["TMPDIR"] = str(root)
    tempfile.tempdir = str(root)
    yield root
    tempfile.tempdir = before_dir
    if before_env is None:
        os.environ.pop("TMPDIR", None)
    else:
        os.environ["TMPDIR"] = before_env


@pytest.fixture(scope="session")
def wine_env(tmp_path_factory):
    """The environment to run a win64 program in with wine (tests/test_native_fmu.py, tests/test_fmi3.py): one
    WINEPREFIX for the run, shared by the xdist workers.  A new prefix is set up by its first program (~6 s
    here: wine's configuration, registry, wineboot), so the first worker to take the lock sets it up once,
    with an empty program, and the tests then start in it in ~0.4 s.  None without wine or MinGW-w64."""
    from fmu_common import MINGW as mingw, WINE as wine

    if wine is None or mingw is None:
        return None
    base = tmp_path_factory.getbasetemp()
    root = (base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base) / "shared_wine"
    root.mkdir(parents=True, exist_ok=True)
    env = {"PATH": "/usr/bin:/bin", "WINEPREFIX": str(root / "prefix"), "WINEDEBUG": "-all", "HOME": str(root)}
    with open(root / "setup.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (root / "ready").exists():
            (root / "empty.c").write_text("int main(void) { return 0; }\n")
            subprocess.run([mingw, "-o", str(root / "empty.exe"), str(root / "empty.c")], check=True,
                           capture_output=True)
            subprocess.run([wine, str(root / "empty.exe")], env=env, capture_output=True, timeout=300)
            (root / "ready").write_text("")
    return env


#: modules whose tests (or module fixtures) take longest, in about that order: run first, so that pytest-xdist
#: hands the short tests out at the end and both workers finish together (collected alphabetically, the
#: report module's group of ~70 s used to start last and run alone)
HEAVY_FIRST = ("test_stability_report.py", "test_fmi3.py", "test_model_exchange.py", "test_cli.py",
               "test_transient_chaos.py", "test_fmu_fuzz.py", "test_fmu_kingpin.py", "test_fmu_fuzz3.py",
               "test_string_hopf.py", "test_string_simulation.py", "test_dde_certified.py")


def pytest_collection_modifyitems(session, config, items):
    """The heavy modules first (:data:`HEAVY_FIRST` order), every module's tests in their own order."""
    rank = {name: i for i, name in enumerate(HEAVY_FIRST)}
    items.sort(key=lambda it: rank.get(it.path.name, len(HEAVY_FIRST)))
