"""The object cache of FMU builds (fmu_build/objcache.py): a translation unit compiled before (same compiler,
flags, text and included headers) is not compiled again, and nothing else is ever reused.

The truths here are definitions, not numbers of the code under test: a library whose C returns a macro
of a header must return the header's value after the header changed (a stale object would return the old
one); two builds of one FMU must give the same doubles whether their objects were compiled or reused
(the FMU is a function of its C text); each build keeps its own identity (GUID).
"""

from __future__ import annotations

import ctypes
import os
import shutil
import zipfile

import pytest

from shimmy_fmu.fmu_build import objcache

CC = shutil.which("gcc") or shutil.which("cc")
pytestmark = pytest.mark.skipif(CC is None, reason="needs a C compiler")


@pytest.fixture
def cache(tmp_path, monkeypatch):
    d = tmp_path / "cache"
    monkeypatch.setenv("SHIMMY_FMU_CACHE", str(d))
    return d / "objects"


def _lib(tmp_path, name, header_value, flags=("-O2", "-fPIC", "-shared")):
    """A two-file library: value() returns VALUE of value.h (+ OFFSET from the flags, 0 by default)."""
    src = tmp_path / name
    src.mkdir(exist_ok=True)
    (src / "value.h").write_text(f"#define VALUE {header_value}\n")
    (src / "a.c").write_text('#include "value.h"\n#ifndef OFFSET\n#define OFFSET 0\n#endif\n'
                             "int value(void) { return VALUE + OFFSET; }\n")
    (src / "b.c").write_text("int twice(int x) { return 2 * x; }\n")
    out = src / "lib.so"
    n0 = objcache.compile_count()
    stats = objcache.build_shared_library(CC, out, [src / "a.c", src / "b.c"], flags, include_dirs=[src])
    assert objcache.compile_count() - n0 == stats["compiled"]
    return ctypes.CDLL(str(out)), stats


def test_a_changed_header_or_flag_is_compiled_again(cache, tmp_path):
    """Same text in another folder: reused; a changed included header or define: compiled, with its new
    value (a stale object would keep the old one)."""
    lib, st = _lib(tmp_path, "one", 7)
    assert (lib.value(), st) == (7, {"compiled": 2, "cached": 0})
    lib, st = _lib(tmp_path, "two", 7)                     # another build folder, same C
    assert (lib.value(), st) == (7, {"compiled": 0, "cached": 2})
    lib, st = _lib(tmp_path, "three", 8)                   # the header a.c includes changed
    assert (lib.value(), st) == (8, {"compiled": 1, "cached": 1})
    lib, st = _lib(tmp_path, "four", 8, flags=("-O2", "-fPIC", "-shared", "-DOFFSET=100"))
    assert (lib.value(), st["compiled"]) == (108, 2)       # other flags: other objects (b.c too)
    assert len(list(cache.glob("*.o"))) == 5


def test_a_damaged_object_is_compiled_afresh(cache, tmp_path):
    """A cached object the linker cannot read (truncated) is compiled again, and replaced in the cache."""
    _lib(tmp_path, "one", 3)
    for o in cache.glob("*.o"):
        o.write_bytes(o.read_bytes()[:40])
    lib, st = _lib(tmp_path, "two", 3)
    assert lib.value() == 3 and lib.twice(21) == 42 and st == {"compiled": 2, "cached": 0}
    lib, st = _lib(tmp_path, "three", 3)
    assert st == {"compiled": 0, "cached": 2}


def test_an_unwritable_cache_compiles_without_it(tmp_path, monkeypatch):
    """The cache folder cannot be made (a file is in the way): the build compiles everything, no error."""
    (tmp_path / "file").write_text("")
    monkeypatch.setenv("SHIMMY_FMU_CACHE", str(tmp_path / "file" / "cache"))
    for name in ("one", "two"):
        lib, st = _lib(tmp_path, name, 5)
        assert lib.value() == 5 and st == {"compiled": 2, "cached": 0}


def test_the_least_recently_used_objects_go_beyond_the_limit(cache, tmp_path, monkeypatch):
    """Beyond MAX_OBJECTS, the oldest objects are removed down to 80 % of it; the new ones stay."""
    monkeypatch.setattr(objcache, "MAX_OBJECTS", 5)
    cache.mkdir(parents=True)
    for i in range(6):
        p = cache / f"old{i}.o"
        p.write_bytes(b"x")
        os.utime(p, (1000 + i, 1000 + i))
    lib, _ = _lib(tmp_path, "one", 1)
    left = sorted(p.name for p in cache.glob("*.o"))
    assert len(left) == 4 and "old0.o" not in left and "old5.o" in left
    assert lib.value() == 1
    _, st = _lib(tmp_path, "two", 1)
    assert st["cached"] == 2


def test_split_flags():
    assert objcache.split_flags(["-O2", "-fPIC", "-shared", "-Wl,-Bsymbolic", "-pthread", "-DX=1", "-lm"]) == (
        ["-O2", "-fPIC", "-pthread", "-DX=1"], ["-fPIC", "-shared", "-Wl,-Bsymbolic", "-pthread", "-lm"])


def test_a_rebuilt_native_fmu_reuses_everything_but_what_is_its_own(cache, tmp_path):
    """The second build of the same native FMU compiles one file (sc_build.c: its GUID, build tag and start
    values), keeps a GUID of its own, and its binary gives the first build's outputs bit for bit; a build
    with another caster length compiles that file only too, and its start value is the new length."""
    from fmpy import read_model_description, simulate_fmu

    from shimmy_fmu.fmu_build.native_build import build_native_fmu

    r1 = build_native_fmu("creep-tyre", {"l": 0.19}, out_dir=tmp_path / "a", win64=False)
    n0 = objcache.compile_count()
    r2 = build_native_fmu("creep-tyre", {"l": 0.19}, out_dir=tmp_path / "b", win64=False)
    assert objcache.compile_count() - n0 == 1
    assert r1.guid != r2.guid
    for r in (r1, r2):
        md = read_model_description(str(r.fmu))
        assert md.guid.strip("{}") == r.guid
        with zipfile.ZipFile(r.fmu) as z:
            assert "sources/sc_build.c" in z.namelist()
            assert ("{" + r.guid + "}").encode() in z.read(f"binaries/linux64/{r.model_identifier}.so")
    runs = [simulate_fmu(str(r.fmu), stop_time=0.5, output_interval=0.01, start_values={"psi_0": 0.01})
            for r in (r1, r2)]
    names = [n for n in runs[0].dtype.names if n != "time"]
    assert all((runs[0][n] == runs[1][n]).all() for n in names)
    assert abs(runs[0]["psi"]).max() > 1e-3
    n0 = objcache.compile_count()
    r3 = build_native_fmu("creep-tyre", {"l": 0.25}, out_dir=tmp_path / "c", win64=False)
    assert objcache.compile_count() - n0 == 1
    from fmpy import extract, instantiate_fmu

    md = read_model_description(str(r3.fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = instantiate_fmu(extract(str(r3.fmu), unzipdir=str(tmp_path / "c_unzipped")), md, fmi_type="CoSimulation")
    try:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        assert fmu.getReal([vr["l"]]) == [0.25]
    finally:
        fmu.freeInstance()


def test_a_rebuilt_pythonfmu_fmu_reuses_its_compiled_functions(cache, tmp_path):
    """The pythonfmu FMU's compiled functions and status shim: the second build (other parameters: they are
    start values, not C) compiles only the shim's identity."""
    from shimmy_fmu.fmu_build import build_fmu

    build_fmu("creep-tyre", {"l": 0.19}, out_dir=tmp_path / "a")
    n0 = objcache.compile_count()
    build_fmu("creep-tyre", {"l": 0.25}, out_dir=tmp_path / "b")
    assert objcache.compile_count() - n0 == 1


def test_misses_compiled_side_by_side_and_a_failure_names_its_source(cache, tmp_path, monkeypatch):
    """The cache misses of one build are compiled side by side (two compilers here, whatever the machine's
    cores): the library is the same function as a one-at-a-time build; when one source does not compile,
    the build raises CompileFailed for that source (its compiler command and message), and the sources
    that did compile are in the cache: the next build compiles only the fixed file."""
    monkeypatch.setattr(objcache, "_cores", lambda: 2)
    lib, st = _lib(tmp_path, "one", 7)
    assert (lib.value(), lib.twice(21), st) == (7, 42, {"compiled": 2, "cached": 0})
    src = tmp_path / "bad"
    src.mkdir()
    (src / "good.c").write_text("int good(void) { return 3; }\n")
    (src / "broken.c").write_text("int broken(void) { return ; \n")
    (src / "also.c").write_text("int also(void) { return 4; }\n")
    with pytest.raises(objcache.CompileFailed) as e:
        objcache.build_shared_library(CC, src / "lib.so", [src / "good.c", src / "broken.c", src / "also.c"],
                                      ("-O2", "-fPIC", "-shared"))
    assert str(src / "broken.c") in e.value.cmd and "error" in e.value.stderr
    (src / "broken.c").write_text("int broken(void) { return 5; }\n")
    st = objcache.build_shared_library(CC, src / "lib.so", [src / "good.c", src / "broken.c", src / "also.c"],
                                       ("-O2", "-fPIC", "-shared"))
    lib = ctypes.CDLL(str(src / "lib.so"))
    assert st == {"compiled": 1, "cached": 2} and (lib.good(), lib.broken(), lib.also()) == (3, 5, 4)
