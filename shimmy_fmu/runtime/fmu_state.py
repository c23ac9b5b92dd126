"""Serialised FMU states as plain data: the versioned header of ``fmu_build/c/STATE_FORMAT.md`` and the
typed-tree payload of the pythonfmu runtime (numpy and the standard library only; never pickle, never
eval).

Header (all little-endian, 128 bytes; the native C runtime writes the same one)::

    offset size  field
    0      8     magic "SHIMMYS1"
    8      4     u32 format version (1)
    12     4     u32 runtime (0 = pythonfmu, 1 = native C)
    16     64    model identifier, NUL padded
    80     32    build tag: the 32 lowercase hex digits of the FMU's GUID (no braces, no dashes)
    112    8     u64 payload length in bytes
    120    8     u64 FNV-1a 64 checksum of the payload
    128    ...   payload

Payload of the pythonfmu runtime: one value of a typed tree, each value a one-byte tag then::

    'N' None          'F' False        'T' True
    'i' int           i64
    'f' float         f64
    's' str           u32 byte length, UTF-8 bytes
    'l' list / 't' tuple   u32 count, the items
    'd' dict          u32 count, then per item: a str value (tag 's'...) and the item's value
    'a' ndarray       u8 dtype ('f' f64, 'i' i64, 'b' u8 booleans), u8 ndim, ndim x u64 shape, raw data

Decoding is strict: every count and size must fit in the bytes that are left, nesting is limited, and
the whole payload must be consumed.  Whatever does not parse raises :class:`StateFormatError` naming
the field.
"""

from __future__ import annotations

import struct

import numpy as np

MAGIC = b"SHIMMYS1"
VERSION = 1
RUNTIME_PYTHONFMU = 0
RUNTIME_NATIVE = 1
HEADER_SIZE = 128
_HEAD = struct.Struct("<8sII64s32sQQ")
_MAX_DEPTH = 32
_FNV_OFFSET = 0xCBF29CE484222325
_FNV_PRIME = 0x100000001B3
_MASK = 0xFFFFFFFFFFFFFFFF
_RUNTIMES = {RUNTIME_PYTHONFMU: "pythonfmu", RUNTIME_NATIVE: "native C"}


class StateFormatError(ValueError):
    """Serialised bytes are not a valid FMU state of this FMU; the message names the field."""


def fnv1a64(data: bytes) -> int:
    """The 64-bit FNV-1a hash of ``data`` (offset basis 0xcbf29ce484222325, prime 0x100000001b3)."""
    h = _FNV_OFFSET
    for b in data:
        h = ((h ^ b) * _FNV_PRIME) & _MASK
    return h


def build_tag(guid: str) -> str:
    """The header's build tag of an FMU with this GUID: its 32 hex digits, lower case."""
    return "".join(ch for ch in guid.lower() if ch in "0123456789abcdef")


def _padded(text: str, n: int, what: str) -> bytes:
    raw = text.encode("utf-8")
    if len(raw) > n:
        raise StateFormatError(f"{what} {text!r} is longer than {n} bytes")
    return raw + b"\0" * (n - len(raw))


def pack_header(model_identifier: str, tag: str, payload: bytes, runtime: int = RUNTIME_PYTHONFMU) -> bytes:
    """The 128-byte header for ``payload``."""
    return _HEAD.pack(MAGIC, VERSION, runtime, _padded(model_identifier, 64, "model identifier"),
                      _padded(tag, 32, "build tag"), len(payload), fnv1a64(payload))


def unpack(data: bytes, model_identifier: str, tag: str, runtime: int = RUNTIME_PYTHONFMU) -> bytes:
    """Check the header of serialised state ``data`` against this FMU and return the payload.

    Raises:
        StateFormatError: naming the first field that mismatches (size, magic, version, runtime,
            model identifier, build tag, payload length, checksum).
    """
    data = bytes(data)
    if len(data) < HEADER_SIZE:
        raise StateFormatError(f"serialized FMU state has {len(data)} bytes, fewer than the {HEADER_SIZE} of "
                               f"its header (empty or truncated)")
    magic, version, rt, mid, btag, n, checksum = _HEAD.unpack_from(data, 0)
    if magic != MAGIC:
        raise StateFormatError(f"serialized FMU state: magic {magic!r} is not {MAGIC!r} (not a shimmy-fmu state)")
    if version != VERSION:
        raise StateFormatError(f"serialized FMU state: format version {version} is not {VERSION}")
    if rt != runtime:
        raise StateFormatError(f"serialized FMU state: runtime {rt} ({_RUNTIMES.get(rt, 'unknown')}) is not "
                               f"{runtime} ({_RUNTIMES.get(runtime, 'unknown')})")
    got_mid = mid.rstrip(b"\0").decode("utf-8", "replace")
    if got_mid != model_identifier:
        raise StateFormatError(f"serialized FMU state: model identifier {got_mid!r} is not {model_identifier!r} "
                               f"(a state of another FMU)")
    got_tag = btag.rstrip(b"\0").decode("utf-8", "replace")
    if got_tag != tag:
        raise StateFormatError(f"serialized FMU state: build tag {got_tag!r} is not {tag!r} (a state of another "
                               f"build of this FMU)")
    if n != len(data) - HEADER_SIZE:
        raise StateFormatError(f"serialized FMU state: payload length {n} in the header, but "
                               f"{len(data) - HEADER_SIZE} bytes follow it (truncated or extended)")
    payload = data[HEADER_SIZE:]
    if fnv1a64(payload) != checksum:
        raise StateFormatError("serialized FMU state: checksum mismatch (the payload was altered)")
    return payload


# --- payload: typed tree ---------------------------------------------------------------------------
_DT = {"f": np.dtype("<f8"), "i": np.dtype("<i8"), "b": np.dtype("u1")}


def encode(value) -> bytes:
    """The payload bytes of a tree of None/bool/int/float/str/list/tuple/dict(str keys)/ndarray.

    Raises:
        StateFormatError: a value of another type (the state must be plain data).
    """
    out: list[bytes] = []
    _enc(value, out, 0)
    return b"".join(out)


def _enc(v, out: list, depth: int) -> None:
    if depth > _MAX_DEPTH:
        raise StateFormatError("FMU state nests too deeply")
    if v is None:
        out.append(b"N")
    elif v is True or v is False or isinstance(v, np.bool_):
        out.append(b"T" if v else b"F")
    elif isinstance(v, (int, np.integer)):
        out.append(b"i" + struct.pack("<q", int(v)))
    elif isinstance(v, (float, np.floating)):
        out.append(b"f" + struct.pack("<d", float(v)))
    elif isinstance(v, str):
        raw = v.encode("utf-8")
        out.append(b"s" + struct.pack("<I", len(raw)) + raw)
    elif isinstance(v, (list, tuple)):
        out.append((b"l" if isinstance(v, list) else b"t") + struct.pack("<I", len(v)))
        for item in v:
            _enc(item, out, depth + 1)
    elif isinstance(v, dict):
        out.append(b"d" + struct.pack("<I", len(v)))
        for k, item in v.items():
            if not isinstance(k, str):
                raise StateFormatError(f"FMU state: dict key {k!r} is not a string")
            _enc(k, out, depth + 1)
            _enc(item, out, depth + 1)
    elif isinstance(v, np.ndarray):
        kind = v.dtype.kind
        code = "b" if kind == "b" else "i" if kind in "iu" else "f" if kind == "f" else None
        if code is None:
            raise StateFormatError(f"FMU state: array of dtype {v.dtype} is not plain numbers")
        a = np.ascontiguousarray(v, dtype=_DT[code])
        out.append(b"a" + code.encode() + struct.pack("<B", a.ndim) + struct.pack(f"<{a.ndim}Q", *a.shape)
                   + a.tobytes())
    else:
        raise StateFormatError(f"FMU state: a value of type {type(v).__name__} is not plain data")


def decode(payload: bytes):
    """The tree of :func:`encode` back from its bytes.

    Raises:
        StateFormatError: the bytes do not parse (unknown tag, a size beyond the end, bytes left over).
    """
    buf = memoryview(bytes(payload))
    value, pos = _dec(buf, 0, 0)
    if pos != len(buf):
        raise StateFormatError(f"FMU state payload: {len(buf) - pos} bytes left over after the value")
    return value


def _need(buf, pos: int, n: int, what: str) -> None:
    if n < 0 or pos + n > len(buf):
        raise StateFormatError(f"FMU state payload: {what} at byte {pos} needs {n} bytes, {len(buf) - pos} left")


def _dec(buf, pos: int, depth: int):
    if depth > _MAX_DEPTH:
        raise StateFormatError("FMU state payload nests too deeply")
    _need(buf, pos, 1, "a tag")
    tag = chr(buf[pos])
    pos += 1
    if tag == "N":
        return None, pos
    if tag == "T":
        return True, pos
    if tag == "F":
        return False, pos
    if tag == "i":
        _need(buf, pos, 8, "an int")
        return struct.unpack_from("<q", buf, pos)[0], pos + 8
    if tag == "f":
        _need(buf, pos, 8, "a float")
        return struct.unpack_from("<d", buf, pos)[0], pos + 8
    if tag == "s":
        _need(buf, pos, 4, "a string length")
        n = struct.unpack_from("<I", buf, pos)[0]
        pos += 4
        _need(buf, pos, n, "a string")
        try:
            return bytes(buf[pos:pos + n]).decode("utf-8"), pos + n
        except UnicodeDecodeError:
            raise StateFormatError(f"FMU state payload: string at byte {pos} is not UTF-8") from None
    if tag in "lt":
        _need(buf, pos, 4, "a list length")
        n = struct.unpack_from("<I", buf, pos)[0]
        pos += 4
        _need(buf, pos, n, "a list (one byte per item at least)")
        items = []
        for _ in range(n):
            item, pos = _dec(buf, pos, depth + 1)
            items.append(item)
        return (items if tag == "l" else tuple(items)), pos
    if tag == "d":
        _need(buf, pos, 4, "a dict length")
        n = struct.unpack_from("<I", buf, pos)[0]
        pos += 4
        _need(buf, pos, 2 * n, "a dict (two bytes per item at least)")
        d = {}
        for _ in range(n):
            k, pos = _dec(buf, pos, depth + 1)
            if not isinstance(k, str):
                raise StateFormatError(f"FMU state payload: dict key before byte {pos} is not a string")
            d[k], pos = _dec(buf, pos, depth + 1)
        return d, pos
    if tag == "a":
        _need(buf, pos, 2, "an array header")
        code, ndim = chr(buf[pos]), buf[pos + 1]
        pos += 2
        if code not in _DT:
            raise StateFormatError(f"FMU state payload: array dtype code {code!r} is not one of f, i, b")
        _need(buf, pos, 8 * ndim, "an array shape")
        shape = struct.unpack_from(f"<{ndim}Q", buf, pos)
        pos += 8 * ndim
        count = 1
        for s in shape:
            count *= s
        nbytes = count * _DT[code].itemsize
        _need(buf, pos, nbytes, "array data")
        a = np.frombuffer(bytes(buf[pos:pos + nbytes]), dtype=_DT[code]).reshape(shape)
        a = a.astype(bool) if code == "b" else a.astype(a.dtype.newbyteorder("="))
        return a, pos + nbytes
    raise StateFormatError(f"FMU state payload: unknown tag {tag!r} at byte {pos - 1}")


def has_nan(value) -> bool:
    """Whether the tree holds a NaN anywhere (a saved state never does: outputs and states are finite)."""
    if isinstance(value, float):
        return value != value
    if isinstance(value, np.ndarray):
        return value.dtype.kind == "f" and bool(np.isnan(value).any())
    if isinstance(value, (list, tuple)):
        return any(has_nan(v) for v in value)
    if isinstance(value, dict):
        return any(has_nan(v) for v in value.values())
    return False
