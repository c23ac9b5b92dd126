"""Compile C into a shared library one translation unit at a time, keeping each object file in a
content-addressed cache: a build compiles only the C it has not compiled before.

An FMU build compiles four to seven C files (the generated model functions, the FMI layer, the
component, the integrator, the native model tables); all but one are the same text in every build of one
model and kind, whatever its parameters: what is a build's own (its GUID and build tag, and for a native
FMU its start values) lives in a file of its own (the native ``sc_build.c``, the pythonfmu shim's
``<id>_identity.c``), so it does not make the rest differ.  The native FMI layer (``fmi2_native.c``,
``fmi3_native.c``) is moreover the same for every model (it includes the fixed ``sc_layer.h``, not the
generated ``sc_model.h``): one object per FMI version, interface and platform.  This is what ccache does,
for our own sources only:

* the key of an object is SHA-256 of the compiler (its path as given and its resolved path), the
  machine, the compile flags, the file's text and the text of every header it includes with
  ``#include "..."`` (recursively, searched in its folder and the ``-I`` folders) and every ``-include``
  header.  System headers (``<math.h>``) are not read: as for the in-process integrator's cache
  (:func:`shimmy_fmu.runtime.dopri_c.library_key`), an upgraded C library reuses the cached objects;
  empty the cache to rebuild;
* the cache is ``<cache_dir>/objects`` (:func:`shimmy_fmu.runtime.dopri_c.cache_dir`: ``$SHIMMY_FMU_CACHE``,
  else ``~/.cache/shimmy-fmu``); objects are written to a temporary name and renamed, so parallel builds
  see a whole object or none; a hit refreshes the object's time, and the least recently used objects are
  removed beyond :data:`MAX_OBJECTS`;
* the sources a build must compile (the cache misses) are compiled side by side, one compiler per core
  (a cold native build of the rigid wheel compiles five);
* a cache that cannot be written (read-only, full) is not an error: the build compiles in its own
  folder as it would without a cache; an object the linker rejects (a damaged file) is compiled
  afresh once.

Compile flags and link flags are split from one flag list (:func:`split_flags`), so the callers keep
their single definition of how an FMU is compiled (``native_build.NATIVE_FLAGS``, ``dopri_c.C_FLAGS``).
"""

from __future__ import annotations

import hashlib
import os
import platform
import re
import shutil
import subprocess
import tempfile
import threading
from pathlib import Path
from typing import Mapping, Sequence

#: at most this many objects stay in the cache (the least recently used go first): a build adds 3-6
#: objects of 5-60 kB, so ~60 MB at most
MAX_OBJECTS = 3000

_INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"', re.M)
_N_COMPILES = 0
_COUNT_LOCK = threading.Lock()


class CompileFailed(Exception):
    """The compiler or linker failed: ``cmd`` (the command) and ``stderr`` (its output)."""

    def __init__(self, cmd: list[str], stderr: str):
        super().__init__(f"{' '.join(cmd)}:\n{stderr[-4000:]}")
        self.cmd, self.stderr = cmd, stderr


def compile_count() -> int:
    """How many translation units this process compiled (cache misses), for tests."""
    return _N_COMPILES


def split_flags(flags: Sequence[str]) -> tuple[list[str], list[str]]:
    """(compile flags, link flags) of one flag list: ``-shared``, ``-static-libgcc``, ``-Wl,...`` and ``-l...``
    link only; ``-pthread`` and ``-fPIC`` both; everything else compiles."""
    comp, link = [], []
    for f in flags:
        if f in ("-shared", "-static-libgcc") or f.startswith(("-Wl,", "-l")):
            link.append(f)
        elif f in ("-pthread", "-fPIC"):
            comp.append(f)
            link.append(f)
        else:
            comp.append(f)
    return comp, link


def objects_dir() -> Path:
    from shimmy_fmu.runtime.dopri_c import cache_dir

    return cache_dir() / "objects"


def _headers(text: str, here: Path, include_dirs: Sequence[Path], seen: dict[str, str]) -> None:
    for name in _INCLUDE.findall(text):
        for d in (here, *include_dirs):
            p = d / name
            if p.is_file():
                key = str(p.resolve())
                if key not in seen:
                    seen[key] = p.read_text(encoding="utf-8", errors="surrogateescape")
                    _headers(seen[key], p.parent, include_dirs, seen)
                break


def object_key(cc: str, compile_flags: Sequence[str], source: Path, include_dirs: Sequence[Path] = (),
               forced_includes: Sequence[str] = ()) -> str:
    """The cache key (SHA-256, hex) of compiling ``source`` with ``cc`` and ``compile_flags``."""
    text = source.read_text(encoding="utf-8", errors="surrogateescape")
    seen: dict[str, str] = {}
    for name in forced_includes:
        _headers(f'#include "{name}"\n', source.parent, include_dirs, seen)
    _headers(text, source.parent, include_dirs, seen)
    h = hashlib.sha256()
    h.update(f"{cc}\0{shutil.which(cc) or cc}\0{platform.machine()}\0".encode())
    h.update("\0".join(compile_flags).encode() + b"\0\0")
    h.update(text.encode("utf-8", "surrogateescape") + b"\0\0")
    # headers by their text only (their paths differ between builds: each build has its own folder)
    for t in sorted(seen.values()):
        h.update(t.encode("utf-8", "surrogateescape") + b"\0")
    return h.hexdigest()


def _run(cmd: list[str]) -> None:
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise CompileFailed(cmd, r.stderr)


def _compile(cc, cflags, src, inc, forced, out: Path) -> None:
    global _N_COMPILES
    cmd = [cc, *cflags, *[a for d in inc for a in ("-I", str(d))], *[a for f in forced for a in ("-include", f)],
           "-c", str(src), "-o", str(out)]
    with _COUNT_LOCK:
        _N_COMPILES += 1
    _run(cmd)


def _compile_all(cc, jobs, inc, forced) -> None:
    """Compile ``jobs`` (compile flags, source, object, cache entry or None), at most one compiler per core at
    a time (the compilers are processes: threads only wait for them); each object is published to the cache
    as soon as it is compiled.  A failure raises the first failing source's CompileFailed (in source order),
    after the other compilers have ended."""
    def one(job):
        cflags, src, local, cached = job
        _compile(cc, cflags, src, inc, forced, local)
        if cached is not None:
            _publish(local, cached)

    workers = min(len(jobs), _cores())
    if workers <= 1:
        for job in jobs:
            one(job)
        return
    from concurrent.futures import ThreadPoolExecutor
    with ThreadPoolExecutor(max_workers=workers) as pool:
        futures = [pool.submit(one, job) for job in jobs]
    for f in futures:
        f.result()


def _cores() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def _publish(local: Path, cached: Path) -> None:
    """Share a compiled object under its key: copied to a private temporary name in the cache and renamed, so
    that another process or thread sees the whole object or none; a cache that cannot be written is skipped."""
    part = None
    try:
        fd, part = tempfile.mkstemp(prefix=f".{cached.stem}.", suffix=".tmp", dir=str(cached.parent))
        os.close(fd)
        shutil.copyfile(local, part)
        os.replace(part, cached)
    except OSError:
        if part is not None:
            try:
                os.unlink(part)
            except OSError:
                pass


def _prune(d: Path) -> None:
    """Remove the least recently used objects beyond :data:`MAX_OBJECTS` (down to 80 % of it), and temporary
    files older than an hour (left by a process killed while publishing)."""
    import time

    try:
        entries = list(os.scandir(d))
        objs = [(e.stat().st_mtime, e.path) for e in entries if e.name.endswith(".o")]
        old = time.time() - 3600
        for e in entries:
            if e.name.endswith(".tmp") and e.stat().st_mtime < old:
                os.unlink(e.path)
    except OSError:
        return
    if len(objs) <= MAX_OBJECTS:
        return
    objs.sort()
    for _, p in objs[:len(objs) - int(0.8 * MAX_OBJECTS)]:
        try:
            os.unlink(p)
        except OSError:
            pass


def build_shared_library(cc: str, out: Path, sources: Sequence[Path], flags: Sequence[str], *,
                         include_dirs: Sequence[Path] = (), forced_includes: Sequence[str] = (),
                         libs: Sequence[str] = ("-lm",),
                         file_flags: Mapping[str, Sequence[str]] | None = None) -> dict:
    """Compile ``sources`` (each with ``flags``' compile part, plus ``file_flags[<file name>]`` after them,
    through the object cache) and link them with ``flags``' link part and ``libs`` into ``out``.  Returns
    ``{"compiled": n, "cached": n}``.

    Raises:
        CompileFailed: the compiler or the linker failed (the command and its output).
    """
    out = Path(out)
    cflags_all, lflags = split_flags(flags)
    inc = [Path(d) for d in include_dirs]
    cdir: Path | None = objects_dir()
    try:
        cdir.mkdir(parents=True, exist_ok=True)
        if not os.access(cdir, os.W_OK):
            cdir = None
    except OSError:
        cdir = None
    stats = {"compiled": 0, "cached": 0}
    with tempfile.TemporaryDirectory(prefix="shimmy_obj_") as tmp:
        objs, from_cache, misses = [], [], []
        for i, src in enumerate(sources):
            src = Path(src)
            local = Path(tmp) / f"{i}_{src.stem}.o"
            cflags = cflags_all + list((file_flags or {}).get(src.name, ()))
            cached = None if cdir is None else cdir / f"{object_key(cc, cflags, src, inc, forced_includes)[:40]}.o"
            if cached is not None and cached.is_file():
                try:
                    os.utime(cached)
                except OSError:
                    pass
                objs.append(cached)
                from_cache.append((src, cached, cflags))
                stats["cached"] += 1
                continue
            objs.append(local)
            misses.append((cflags, src, local, cached))
        _compile_all(cc, misses, inc, forced_includes)
        stats["compiled"] += len(misses)
        link = [cc, *lflags, "-o", str(out), *[str(o) for o in objs], *libs]
        try:
            _run(link)
        except CompileFailed:
            if not from_cache:
                raise
            # a cached object the linker rejects (damaged or truncated): compile those afresh, once
            for k, (src, cached, cflags) in enumerate(from_cache):
                local = Path(tmp) / f"fresh_{k}_{src.stem}.o"
                _compile(cc, cflags, src, inc, forced_includes, local)
                stats["compiled"] += 1
                stats["cached"] -= 1
                objs[objs.index(cached)] = local
                _publish(local, cached)           # the fresh object takes the damaged one's place
            _run([cc, *lflags, "-o", str(out), *[str(o) for o in objs], *libs])
    if cdir is not None and stats["compiled"]:
        _prune(cdir)
    return stats
