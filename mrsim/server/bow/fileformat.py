"""The vocabulary file format: plain arrays plus a JSON header (version, tree shape, free info,
SHA-256 of the arrays), stored as a compressed ``.npz`` (no pickle). Float centres are
quantised to 8 bits per component (a SIFT vocabulary of 10^4 words takes ~1.2 MB).

These functions know the arrays, not the :class:`~mrsim.server.bow.vocabulary.Vocabulary`
class: ``encode`` takes its fields, ``decode`` returns the keyword arguments that rebuild it.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import zipfile
from pathlib import Path

import numpy as np

from mrsim.atomic import atomic_write
from mrsim.errors import MrsimError

FORMAT_VERSION = 1
_ARRAY_NAMES = ("centres", "children", "word_of_node", "idf")
_QUANT_NAMES = ("centres_lo", "centres_step")


class VocabularyError(MrsimError):
    """A vocabulary file that is missing, corrupt, or does not fit the descriptors given."""


def encode(*, binary: bool, branching: int, depth: int, info: dict, centres, children: np.ndarray,
           word_of_node: np.ndarray, idf: np.ndarray) -> dict[str, np.ndarray]:
    """A vocabulary's fields as plain arrays with their JSON header; ``centres`` is the binary
    centre array, or the float centres' (codes, offset, step)."""
    arrays = {"children": children, "word_of_node": word_of_node, "idf": idf}
    if binary:
        arrays["centres"] = centres
    else:
        code, lo, step = centres
        arrays.update(centres=code, centres_lo=lo, centres_step=step)
    header = {
        "format_version": FORMAT_VERSION,
        "binary": binary,
        "branching": branching,
        "depth": depth,
        "info": info,
        "sha256": digest(arrays),
    }
    return {"header": np.array(json.dumps(header, sort_keys=True)), **arrays}


def decode(arrays: dict[str, np.ndarray], source: str = "arrays") -> dict:
    """The keyword arguments of ``Vocabulary(...)`` from :func:`encode`'s arrays, verifying
    version and checksum (VocabularyError)."""
    try:
        header = json.loads(str(arrays["header"]))
        names = _ARRAY_NAMES if header["binary"] else _ARRAY_NAMES + _QUANT_NAMES
        data = {k: np.asarray(arrays[k]) for k in names}
    except (KeyError, ValueError, TypeError) as exc:
        raise VocabularyError(f"{source} is not a valid vocabulary ({exc})") from None
    if header.get("format_version") != FORMAT_VERSION:
        raise VocabularyError(
            f"{source} has vocabulary format_version {header.get('format_version')!r}; "
            f"this mrsim reads {FORMAT_VERSION}"
        )
    if header.get("sha256") != digest(data):
        raise VocabularyError(f"{source} is corrupt (checksum mismatch)")
    if not header["binary"]:
        data["centres"] = (data["centres"], data.pop("centres_lo"), data.pop("centres_step"))
    return dict(
        binary=header["binary"],
        branching=header["branching"],
        depth=header["depth"],
        info=header.get("info"),
        **data,
    )


def write_npz(path: str | os.PathLike, arrays: dict[str, np.ndarray]) -> Path:
    """Write ``arrays`` as a compressed ``.npz`` atomically (temp file + rename)."""
    path = Path(path)
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    atomic_write(path, lambda fh: fh.write(buf.getvalue()))
    return path


def read_npz(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """The arrays of a vocabulary file; a missing or unreadable file is a VocabularyError."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as npz:
            return {k: npz[k] for k in npz.files}
    except FileNotFoundError:
        raise VocabularyError(f"vocabulary file {path} does not exist") from None
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise VocabularyError(f"vocabulary file {path} cannot be read ({exc})") from None


def quantise(centres: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Float rows -> (uint8 codes, per-component offset, step): 256 levels over each range."""
    x = np.asarray(centres, dtype=np.float32)
    lo = x.min(axis=0)
    span = x.max(axis=0) - lo
    step = np.where(span > 0, span / 255.0, 1.0).astype(np.float32)
    code = np.clip(np.rint((x - lo) / step), 0, 255).astype(np.uint8)
    return code, lo.astype(np.float32), step


def digest(arrays: dict[str, np.ndarray]) -> str:
    """SHA-256 of named arrays (names, dtypes, shapes and bytes), in name order."""
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}:{a.dtype.str}:{a.shape}".encode())
        h.update(a.tobytes())
    return h.hexdigest()
