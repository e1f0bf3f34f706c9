"""Content-addressed on-disk cache under ``$MRSIM_CACHE`` (default ``~/.cache/mrsim``).

Entries are small files named by the SHA-256 of their key, each holding a dict of arrays in one
flat binary layout (read with a single ``read``, no zip or ``.npy`` header parsing: a warm mh123
run reads ~3,000 of them)::

    b"MRSIMARR" | u32 header length | JSON header | raw array bytes ... | u32 CRC32 of the rest

The JSON header holds the entry's key (checked on read) and each array's name, dtype, shape and
byte offset. Entries are written to a temporary file and moved into place with ``os.replace``,
so a crash or Ctrl-C never leaves a partial entry; a truncated, corrupt or mismatching entry
reads as missing (and is rebuilt by the caller), and is reported in one line on stderr. Entries
of the older ``.npz`` layout are read once and rewritten in this one. A cache folder that cannot
be written is a :class:`CacheError` (one line: which folder, why, and what to do).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import struct
import zipfile
import zlib
from pathlib import Path

import numpy as np

from mrsim.atomic import atomic_write
from mrsim.errors import MrsimError

MAGIC = b"MRSIMARR"
_U32 = struct.Struct("<I")


class CacheError(MrsimError):
    """The cache folder cannot be written."""


def cache_root() -> Path:
    return Path(os.environ.get("MRSIM_CACHE") or Path.home() / ".cache" / "mrsim")


def not_writable(folder: Path, exc: OSError) -> CacheError:
    """The one-line error for a cache folder that cannot be written."""
    why = exc.strerror or type(exc).__name__
    return CacheError(
        f"MRSIM_CACHE: cannot write the cache folder {folder} ({why}); set MRSIM_CACHE to a "
        f"writable folder (default ~/.cache/mrsim)")


def check_writable(root: Path | None = None) -> None:
    """Raise :class:`CacheError` now, rather than after the first computed entry, when the
    cache folder cannot be created or written."""
    import tempfile

    root = root or cache_root()
    try:
        root.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=root):
            pass
    except OSError as exc:
        raise not_writable(root, exc) from None


def atomic_put(path: Path, data: bytes, suffix: str, root: Path) -> None:
    """Write an entry atomically; a folder that cannot be written is a :class:`CacheError`."""
    try:
        atomic_write(path, lambda f: f.write(data), suffix=suffix)
    except OSError as exc:
        raise not_writable(root, exc) from None


def report_corrupt(path: Path, why: str) -> None:
    """One line on stderr for an entry that failed verification (it is computed again)."""
    import sys

    print(f"mrsim: cache entry {path} is corrupt ({why}); computing it again", file=sys.stderr)


def key_digest(key: dict) -> str:
    return hashlib.sha256(json.dumps(key, sort_keys=True, default=str).encode()).hexdigest()


def file_token(path: str | os.PathLike) -> str:
    """A short content digest of a file (16 hex digits of SHA-256): how caches and run stores
    tell one version of a data file (weights, vocabulary) from another."""
    with open(path, "rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()[:16]


def key_text(key: dict) -> str:
    """The JSON text of a key that names its entry and is kept in it."""
    return json.dumps(key, sort_keys=True, default=str)


_key_text = key_text


def pack_arrays(key: dict, arrays: dict[str, np.ndarray]) -> bytes:
    """One entry's bytes: magic, header (key + array table), array data, CRC32."""
    table, chunks, offset = [], [], 0
    for name, a in arrays.items():
        a = np.asarray(a)
        a = a if a.flags.c_contiguous else a.copy(order="C")  # (ascontiguousarray makes 0-d 1-d)
        if a.dtype.hasobject:
            raise TypeError(f"array '{name}' has dtype object; the cache stores plain arrays only")
        table.append([name, a.dtype.str, list(a.shape), offset])
        chunks.append(a.tobytes())
        offset += a.nbytes
    header = json.dumps({"key": _key_text(key), "arrays": table}).encode()
    body = b"".join([MAGIC, _U32.pack(len(header)), header, *chunks])
    return body + _U32.pack(zlib.crc32(body))


def unpack_arrays(blob: bytes, key: dict) -> dict[str, np.ndarray] | None:
    """The arrays of an entry written by :func:`pack_arrays` for ``key``; None when the bytes
    are truncated, corrupt or belong to another key."""
    return _unpack(blob, key)[0]


def _unpack(blob: bytes, key: dict, key_text: str | None = None
            ) -> tuple[dict[str, np.ndarray] | None, str]:
    """:func:`unpack_arrays`, and why an entry was refused ("" when it was not); ``key_text``
    is ``key``'s JSON when the caller has it already."""
    n_head = len(MAGIC) + _U32.size
    if len(blob) < n_head + _U32.size or not blob.startswith(MAGIC):
        return None, "truncated or not a cache entry"
    body = memoryview(blob)[:-_U32.size]
    if zlib.crc32(body) != _U32.unpack_from(blob, len(blob) - _U32.size)[0]:
        return None, "checksum mismatch"
    (h_len,) = _U32.unpack_from(blob, len(MAGIC))
    try:
        header = json.loads(bytes(body[n_head:n_head + h_len]))
    except ValueError:
        return None, "unreadable header"
    if header.get("key") != (_key_text(key) if key_text is None else key_text):
        return None, "holds another key"
    data = body[n_head + h_len:]
    private = not data.readonly  # a bytearray read for this call: its arrays need no copy
    out = {}
    for name, dtype, shape, offset in header["arrays"]:
        dt = np.dtype(dtype)
        count = math.prod(shape)
        if offset + count * dt.itemsize > len(data):
            return None, "array data shorter than its header says"
        a = np.frombuffer(data, dtype=dt, count=count, offset=offset).reshape(tuple(shape))
        # callers may modify what they get; a view only where it is aligned (a misaligned
        # array is slow in numpy and makes some extensions abort, e.g. rerun's Arrow export)
        out[name] = a if private and a.flags.aligned else a.copy()
    return out, ""


def _read_private(path: str | Path) -> bytearray:
    """A file's bytes in a buffer of their own (writable, so arrays need not be copied out)."""
    with open(path, "rb", buffering=0) as f:
        buf = bytearray(os.fstat(f.fileno()).st_size)
        got = 0
        with memoryview(buf) as view:
            while got < len(buf):
                n = f.readinto(view[got:])
                if not n:  # shorter than it was a moment ago: fails verification
                    break
                got += n
    del buf[got:]
    return buf


class ArrayCache:
    """One namespace (sub-folder) of the cache holding dicts of arrays."""

    SUFFIX = ".arr"

    def __init__(self, namespace: str, root: Path | None = None):
        self.dir = (root or cache_root()) / namespace
        self._dir_text = os.fspath(self.dir)

    def path(self, key: dict, key_text: str | None = None) -> Path:
        """Where ``key``'s entry lives (``key_text``: :func:`key_text` of it, if known)."""
        return Path(self._path_of(_key_text(key) if key_text is None else key_text))

    def _path_of(self, key_text: str) -> str:
        d = hashlib.sha256(key_text.encode()).hexdigest()  # = key_digest(key)
        return os.path.join(self._dir_text, d[:2], d + self.SUFFIX)  # no Path: ~30 us each

    def get(self, key: dict, key_text: str | None = None) -> dict[str, np.ndarray] | None:
        """``key``'s arrays, or None (``key_text``: :func:`key_text` of ``key``, if known)."""
        # worked out once: it names the file and is checked against the entry's header
        text = _key_text(key) if key_text is None else key_text
        p = self._path_of(text)
        try:
            blob = _read_private(p)
        except FileNotFoundError:
            return self._migrate(key, Path(p).with_suffix(".npz"))
        except OSError:
            return None
        arrays, why = _unpack(blob, key, text)
        if arrays is None:
            report_corrupt(p, why)
        return arrays

    def put(self, key: dict, arrays: dict[str, np.ndarray]) -> None:
        blob = pack_arrays(key, arrays)
        atomic_put(self.path(key), blob, self.SUFFIX, self.dir)

    def _migrate(self, key: dict, legacy: Path) -> dict[str, np.ndarray] | None:
        """An entry of the older ``.npz`` layout, rewritten in the current one (else None)."""
        if not legacy.is_file():
            return None
        try:
            with np.load(legacy, allow_pickle=False) as z:
                if str(z["__key__"]) != _key_text(key):
                    return None
                arrays = {k: z[k] for k in z.files if k != "__key__"}
        except (OSError, KeyError, ValueError, zipfile.BadZipFile, EOFError):
            return None
        self.put(key, arrays)
        legacy.unlink(missing_ok=True)
        return arrays
