"""The FMI 2.0 call/state guard (fmu_build/c/fmi2_guard.h) and the serialized-state format
(shimmy_fmu/runtime/fmu_state.py, fmu_build/c/STATE_FORMAT.md).

The C unit test (tests/c_guard/test_guard.c) writes out the answers of the FMI 2.0.4 state table
(sec. 4.2.4 and its footnotes) case by case; it is compiled with -std=c99 -Wall -Wextra -pedantic
-Werror (the header must stay plain C99) and run here."""

from __future__ import annotations

import shutil
import struct
import subprocess
from pathlib import Path

import numpy as np
import pytest

from shimmy_fmu.runtime import fmu_state as fs

HERE = Path(__file__).resolve().parent


def _guard_dir() -> Path:
    import shimmy_fmu.fmu_build as fb

    return Path(fb.__file__).resolve().parent / "c"


@pytest.mark.skipif(shutil.which("gcc") is None and shutil.which("cc") is None, reason="no C compiler")
def test_guard_c_unit(tmp_path):
    """Every case of tests/c_guard/test_guard.c: the issue's illegal sequences (exit without enter,
    enter twice, setupExperiment after init, terminate twice, doStep/setReal after terminate) are
    refused, the normal sequence is allowed, and per-variable sets follow the spec's footnotes."""
    cc = shutil.which("gcc") or shutil.which("cc")
    exe = tmp_path / "test_guard"
    r = subprocess.run([cc, "-std=c99", "-Wall", "-Wextra", "-pedantic", "-Werror", f"-I{_guard_dir()}",
                        "-o", str(exe), str(HERE / "c_guard" / "test_guard.c")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    r = subprocess.run([str(exe)], capture_output=True, text=True, timeout=30)
    assert r.returncode == 0 and r.stdout.startswith("ok"), r.stdout


def test_guard_installed_as_package_data():
    """The header and the format spec ship with shimmy_fmu.fmu_build (n13's native runtime includes it)."""
    assert (_guard_dir() / "fmi2_guard.h").is_file()
    assert (_guard_dir() / "STATE_FORMAT.md").is_file()


def test_fnv1a64_known_answers():
    """Published FNV-1a 64-bit test vectors (Fowler/Noll/Vo reference test suite, fnv-test.c):
    "" -> 0xcbf29ce484222325 (the offset basis), "a" -> 0xaf63dc4c8601ec8c,
    "foobar" -> 0x85944171f73967e8."""
    assert fs.fnv1a64(b"") == 0xCBF29CE484222325
    assert fs.fnv1a64(b"a") == 0xAF63DC4C8601EC8C
    assert fs.fnv1a64(b"foobar") == 0x85944171F73967E8


def _tree():
    return {"values": [0.1, None, 3, True, -0.0, 1e300], "phase": 2, "engine": {
        "t": 0.25, "x": np.array([1.0, -2.5, np.pi]), "mode": "rolling", "pend": (1, "e", 2.0),
        "K": np.arange(12.0).reshape(3, 4), "idx": np.array([1, -2], dtype=np.int64),
        "flags": np.array([True, False])}, "t_stop": float("inf")}


def test_state_round_trip_bit_exact():
    """Header + typed tree round trip: every float bit for bit (compared as raw bytes), types kept
    (tuple stays tuple, bool stays bool, None stays None)."""
    tree = _tree()
    payload = fs.encode(tree)
    data = fs.pack_header("shimmy_x", "0123456789abcdef0123456789abcdef", payload) + payload
    assert data[:8] == b"SHIMMYS1" and len(data) == 128 + len(payload)
    back = fs.decode(fs.unpack(data, "shimmy_x", "0123456789abcdef0123456789abcdef"))
    assert back["values"] == tree["values"] and type(back["values"][3]) is bool and back["values"][1] is None
    assert struct.pack("<d", back["values"][4]) == struct.pack("<d", -0.0)
    e, e0 = back["engine"], tree["engine"]
    for k in ("x", "K", "idx", "flags"):
        assert e[k].dtype.kind == e0[k].dtype.kind and e[k].shape == e0[k].shape
        assert e[k].tobytes() == e0[k].tobytes()
    assert e["pend"] == (1, "e", 2.0) and isinstance(e["pend"], tuple)
    assert back["t_stop"] == float("inf")


@pytest.mark.parametrize("mutate, field", [
    (lambda d: b"", "fewer than"),
    (lambda d: d[:100], "fewer than"),
    (lambda d: d[:-1], "payload length"),
    (lambda d: d + b"x", "payload length"),
    (lambda d: b"XHIMMYS1" + d[8:], "magic"),
    (lambda d: d[:8] + struct.pack("<I", 2) + d[12:], "format version"),
    (lambda d: d[:12] + struct.pack("<I", 1) + d[16:], "runtime"),
    (lambda d: d[:16] + b"shimmy_y".ljust(64, b"\0") + d[80:], "model identifier"),
    (lambda d: d[:80] + b"f" * 32 + d[112:], "build tag"),
    (lambda d: d[:-3] + bytes([d[-3] ^ 1]) + d[-2:], "checksum"),
    (lambda d: b"cos\nsystem\n(S'touch /tmp/x'\ntR.", "fewer than"),
    (lambda d: b"cos\nsystem\n(S'touch /tmp/x'\ntR." * 10, "magic"),
])
def test_state_header_mismatch_names_field(mutate, field):
    """Each damaged or foreign state is refused with a message naming the mismatching field."""
    payload = fs.encode(_tree())
    data = fs.pack_header("shimmy_x", "0123456789abcdef0123456789abcdef", payload) + payload
    with pytest.raises(fs.StateFormatError, match=field):
        fs.unpack(mutate(data), "shimmy_x", "0123456789abcdef0123456789abcdef")


@pytest.mark.parametrize("payload", [b"", b"Z", b"s\xff\xff\xff\xff", b"l\x05\x00\x00\x00N", b"NN",
                                     b"a" + b"f\x01" + struct.pack("<Q", 2**40), b"d\x01\x00\x00\x00iAAAAAAAAN",
                                     b"l\x01\x00\x00\x00" * 40 + b"N"])
def test_payload_garbage_refused(payload):
    """Payloads that do not parse (empty, unknown tag, sizes beyond the end, bytes left over, a
    non-string key, nesting deeper than 32) raise StateFormatError, never anything else."""
    with pytest.raises(fs.StateFormatError):
        fs.decode(payload)


def test_encode_refuses_objects():
    """Only plain data can be encoded (an object would need pickle)."""
    with pytest.raises(fs.StateFormatError, match="not plain data"):
        fs.encode({"f": object()})
