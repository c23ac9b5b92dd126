r"""Parameter sweeps of co-simulations, serial or on Dask (``dask.distributed``): one task per run.

    from shimmy_fmu.harness.sweep import sweep
    rates = sweep("examples/scenarios/creep_tyre_on_caster.toml", "car.l", [0.18, 0.2, 0.22], 1e-4,
                  workers=2)                    # a LocalCluster of 2 processes; or scheduler="tcp://..."

Each run is a task; its inputs travel with it: the scenario as parsed TOML data and the bytes of
every FMU the scenario names by ``path`` (so workers on other machines need no shared folder),
written by the worker into a temporary folder of its own.  FMUs the scenario builds from
``model`` are built on the worker (into its FMU cache, :func:`~.scenario.build_cached`; builds are
atomic, so workers on one machine share them).  Results are gathered in the order of the values
and are the numbers a serial run gives (the runs are deterministic; tests compare them exactly).

Dask rather than multiprocessing: the same code runs on the machine's cores (a ``LocalCluster`` of
processes, the default — pythonfmu FMUs hold the GIL, so threads would not run in parallel) and on
an existing cluster given by its scheduler address.
"""

from __future__ import annotations

import atexit
import hashlib
import os
import shutil
import tempfile
import tomllib
from dataclasses import asdict
from pathlib import Path
from typing import Sequence

from shimmy_fmu.errors import ParameterError

from .verdict import RunRate, run_rate


def scenario_payload(scenario, allowed_dirs: Sequence[str | os.PathLike] = ()) -> dict:
    """The scenario file as data plus the bytes of the FMU files it names (what a task carries).

    FMU paths are resolved exactly as :func:`~.scenario.load_scenario` does (relative to the
    scenario file, or absolute), by loading the scenario first; on the worker each file is written
    as ``fmus/<instance>.fmu`` inside a temporary folder of its own (instance names are checked).

    Raises:
        ScenarioError: the scenario does not load.
    """
    from .scenario import Scenario, load_scenario

    if isinstance(scenario, Scenario):     # loaded by the caller (the verdict loads once)
        s = scenario
        if s.source is None:
            raise ParameterError("a scenario for Dask tasks must come from a .toml file (its source is sent)")
        src = Path(s.source)
    else:
        src = Path(scenario)
        s = load_scenario(src, allowed_dirs=list(allowed_dirs))
    data = tomllib.loads(src.read_text(encoding="utf-8"))
    files = {}
    for name, spec in s.fmus.items():
        if spec.path is not None:
            files[name] = Path(spec.path).read_bytes()
            data["fmus"][name]["path"] = f"fmus/{name}.fmu"
    return {"data": data, "files": files, "name": src.stem}


_WORKER_DIRS: dict[str, str] = {}


def _scratch_root() -> str | None:
    """The Dask worker's own scratch folder (Dask removes it when the worker closes), or None outside a
    Dask worker."""
    try:
        from distributed import get_worker

        return get_worker().local_directory
    except (ImportError, ValueError, AttributeError):
        return None


def _worker_dir(payload: dict) -> str:
    """The folder (one per payload and process) where a worker keeps the payload's FMU files: inside the
    Dask worker's scratch folder (removed with the worker), else a temporary folder removed at exit."""
    h = hashlib.sha256()
    for name in sorted(payload["files"]):
        h.update(name.encode())
        h.update(hashlib.sha256(payload["files"][name]).digest())
    key = h.hexdigest()
    d = _WORKER_DIRS.get(key)
    if d is None or not os.path.isdir(d):
        root = _scratch_root()
        d = tempfile.mkdtemp(prefix="shimmy_sweep_", dir=root)
        if root is None:
            atexit.register(shutil.rmtree, d, True)
        os.makedirs(os.path.join(d, "fmus"))
        for name, blob in payload["files"].items():
            if "/" in name or "\\" in name or name.startswith("."):
                raise ParameterError(f"FMU instance name '{name}' cannot name a file")
            with open(os.path.join(d, "fmus", f"{name}.fmu"), "wb") as f:
                f.write(blob)
        _WORKER_DIRS[key] = d
    return d


def run_task(payload: dict, vary: str, value: float, step: float, signal: str | None = None,
             amplitude: float = 1.0) -> dict:
    """One run of a sweep (what a Dask task executes): :func:`~.verdict.run_rate` as a dict."""
    d = _worker_dir(payload)
    r = run_rate(payload["data"], vary, value, step, signal=signal, base_dir=d, amplitude=amplitude)
    return asdict(r)


class _Cluster:
    """A Dask client on an existing scheduler or on a LocalCluster of processes (closed by close())."""

    def __init__(self, scheduler: str | None = None, workers: int | None = None):
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError as exc:   # pragma: no cover - dask is a dependency
            raise ParameterError(f"Dask is not installed ({exc}); pip install 'dask[distributed]'") from None
        self.cluster = None
        if scheduler:
            self.client = Client(scheduler)
        else:
            n = workers or os.cpu_count() or 1
            # ":0": the scheduler's HTTP server on a free port (with None it still tries 8787 and warns when
            # another cluster, or a parallel test, holds it)
            self.cluster = LocalCluster(n_workers=int(n), threads_per_worker=1, processes=True,
                                        dashboard_address=":0")
            self.client = Client(self.cluster)

    def map(self, payload: dict, vary: str, values: Sequence[float], step: float, signal) -> list[RunRate]:
        return self.map_points(payload, vary, [(v, step, 1.0) for v in values], signal)

    def map_points(self, payload: dict, vary: str, points, signal) -> list[RunRate]:
        """One task per (value, step, amplitude), all submitted at once; results in order.  The
        slowest tasks (smallest steps) are submitted first so that the workers finish together."""
        # scatter once per payload (a list: a dict would be scattered key by key, under its keys)
        if getattr(self, "_payload", None) is not payload:
            self._payload, self._fut = payload, self.client.scatter([payload], broadcast=True)[0]
        fut = self._fut
        # longest first (a run's cost is about 1/step) onto the least-loaded worker, pinned: left
        # to itself the scheduler put both tasks of a round on the worker that received the
        # scattered payload first (measured: two 0.5 s tasks took 1.0 s on two idle workers)
        order = sorted(range(len(points)), key=lambda i: points[i][1])
        try:
            addrs = sorted(self.client.scheduler_info().get("workers", {}))
        except Exception:  # noqa: BLE001 - unknown workers: let the scheduler place the tasks
            addrs = []
        load = {a: 0.0 for a in addrs}
        futures = {}
        for i in order:
            kw = {}
            if addrs:
                w = min(addrs, key=lambda a: load[a])
                load[w] += 1.0 / float(points[i][1])
                kw = {"workers": [w], "allow_other_workers": False}
            futures[i] = self.client.submit(run_task, fut, vary, float(points[i][0]), float(points[i][1]), signal,
                                            float(points[i][2]), pure=False, **kw)
        done = dict(zip(order, self.client.gather([futures[i] for i in order])))
        return [RunRate(**done[i]) for i in range(len(points))]   # in the order of the points

    def warm_up(self, payload: dict, vary: str, point, signal) -> float:
        """One run on every worker (imports, FMU files unpacked, first instantiation), so that a
        timed verdict does not pay them on one worker in its middle.  Returns the wall time [s]."""
        import time
        t = time.perf_counter()
        if getattr(self, "_payload", None) is not payload:
            self._payload, self._fut = payload, self.client.scatter([payload], broadcast=True)[0]
        addrs = list(self.client.scheduler_info().get("workers", {}))
        futs = [self.client.submit(run_task, self._fut, vary, float(point[0]), float(point[1]), signal,
                                   float(point[2]), pure=False, workers=[a], allow_other_workers=False)
                for a in addrs]
        self.client.gather(futs)
        return time.perf_counter() - t

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def sweep(scenario: str | os.PathLike, vary: str, values: Sequence[float], step: float, *,
          scheduler: str | None = None, workers: int | None = None, serial: bool = False, signal: str | None = None,
          allowed_dirs: Sequence[str | os.PathLike] = ()) -> list[RunRate]:
    """Growth rates of the scenario at each of ``values`` of ``vary`` (one co-simulation each).

    Args:
        scenario: a scenario file (.toml).
        vary: "fmu.name"; values: its values; step: macro step [s].
        scheduler: address of an existing Dask scheduler; workers: size of a LocalCluster (default:
            the machine's cores); serial: run in this process instead.
        signal: the fitted variable (default: the first recorded).

    Returns:
        One :class:`~.verdict.RunRate` per value, in order.
    """
    payload = scenario_payload(scenario, allowed_dirs)
    if serial:
        return [RunRate(**run_task(payload, vary, v, step, signal)) for v in values]
    c = _Cluster(scheduler, workers)
    try:
        return c.map(payload, vary, values, step, signal)
    finally:
        c.close()


def dask_evaluator(scenario, vary: str, *, scheduler: str | None = None,
                   workers: int | None = None, signal: str | None = None, allowed_dirs: Sequence = ()):
    """An :class:`~.verdict.Evaluator` for :func:`~.verdict.shimmy_verdict` running each point as
    a Dask task; its ``workers`` (the cluster's, or ``workers``) is the k of the verdict's
    k-section: k points per round and macro step, every macro step's points of a round submitted
    together.  Returns ``(evaluate, close)``."""
    from .verdict import Evaluator

    if workers is not None and int(workers) < 1:
        raise ParameterError(f"--workers {workers}: need at least 1 worker process")
    payload = scenario_payload(scenario, allowed_dirs)
    c = _Cluster(scheduler, workers)
    n = workers
    if n is None:
        try:
            n = len(c.client.scheduler_info().get("workers", {})) or 1
        except Exception:  # noqa: BLE001 - an unknown cluster size: two points per round
            n = 2

    class _Dask(Evaluator):
        def __call__(self, points):
            return c.map_points(payload, vary, list(points), signal)

    ev = _Dask()
    ev.workers = int(n)
    ev.warm_up = lambda point: c.warm_up(payload, vary, point, signal)
    return ev, c.close
