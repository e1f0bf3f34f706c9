"""Rendered grey frames, content-addressed under ``$MRSIM_CACHE/synth-frames``.

An entry is the frame's PNG (zlib Huffman-only with the "up" filter: about 240 kB, encoded in
~4 ms and decoded in ~3 ms of CPU, where rendering takes ~9 ms) behind a small header
holding a BLAKE2 digest of the PNG bytes; a read that fails the digest or does not decode to the
expected size is a miss (the entry is removed, reported in one line on stderr, and the frame
re-rendered). Entries are written to a temporary file and moved into place with ``os.replace``,
so an interrupted write (Ctrl-C) leaves no entry at all rather than a corrupt one; a folder that
cannot be written is a one-line :class:`mrsim.cache.CacheError`.

A sequence only keeps the frames that something reads back: one asked for with its depth (the
feature path) is not written, since its reader renders again for the depth anyway (see
:meth:`mrsim.data.synth.sequence.SyntheticSequence.image`).

Cost is bounded: the folder is kept under a byte budget (``$MRSIM_FRAME_CACHE_MB``, default
2048; 0 turns the frame cache off) by deleting the least recently used entries. Depth is not
cached: re-rendering a frame (about 10 ms, depth included) costs little more than decoding a
16-bit depth PNG plus the grey one, and encoding it would double every cold frame's cost.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numpy as np

from mrsim.cache import atomic_put, cache_root, key_digest, report_corrupt

NAMESPACE = "synth-frames"
_MAGIC = b"MRSIMFR1"
_DIGEST_BYTES = 16
DEFAULT_BUDGET_MB = 2048


def frame_cache_budget_bytes() -> int:
    """The byte budget from ``$MRSIM_FRAME_CACHE_MB`` (0 disables the cache)."""
    from mrsim.errors import ConfigError

    text = os.environ.get("MRSIM_FRAME_CACHE_MB", str(DEFAULT_BUDGET_MB)).strip()
    try:
        mb = float(text)
    except ValueError:
        raise ConfigError(
            f"MRSIM_FRAME_CACHE_MB must be a number of megabytes (0 disables), got '{text}'"
        ) from None
    if mb < 0:
        raise ConfigError(f"MRSIM_FRAME_CACHE_MB must be >= 0, got {mb:g}")
    return int(mb * 1024 * 1024)


def _digest(data: bytes) -> bytes:
    return hashlib.blake2b(data, digest_size=_DIGEST_BYTES).digest()


class FrameCache:
    """Grey uint8 frames by key (a JSON-able dict), under a byte budget."""

    def __init__(self, root: Path | None = None, budget_bytes: int | None = None):
        self.dir = (root or cache_root()) / NAMESPACE
        self.budget_bytes = frame_cache_budget_bytes() if budget_bytes is None else budget_bytes
        self._size_estimate: int | None = None  # bytes on disk, counted once, then tracked

    @property
    def enabled(self) -> bool:
        return self.budget_bytes > 0

    def path(self, key: dict) -> Path:
        d = key_digest(key)
        return self.dir / d[:2] / f"{d}.frame"

    def get(self, key: dict, shape_hw: tuple[int, int]) -> np.ndarray | None:
        if not self.enabled:
            return None
        import cv2

        p = self.path(key)
        try:
            blob = p.read_bytes()
        except OSError:
            return None
        head = len(_MAGIC) + _DIGEST_BYTES
        png = blob[head:]
        if blob[: len(_MAGIC)] != _MAGIC or blob[len(_MAGIC) : head] != _digest(png):
            return self._corrupt(p, "digest mismatch")
        image = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_UNCHANGED)
        if image is None or image.dtype != np.uint8 or image.shape != tuple(shape_hw):
            return self._corrupt(p, "not a frame of the expected size")
        try:
            os.utime(p)  # recently used: evicted last
        except OSError:
            pass
        return image

    def put(self, key: dict, image: np.ndarray) -> None:
        if not self.enabled:
            return
        import cv2

        ok, buf = cv2.imencode(".png", image, [
            cv2.IMWRITE_PNG_COMPRESSION, 1,
            cv2.IMWRITE_PNG_STRATEGY, cv2.IMWRITE_PNG_STRATEGY_HUFFMAN_ONLY,
            cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_UP,
        ])
        if not ok:
            raise RuntimeError("PNG encoding of a rendered frame failed")
        png = buf.tobytes()
        atomic_put(self.path(key), _MAGIC + _digest(png) + png, ".frame", self.dir)
        self._account(len(png) + len(_MAGIC) + _DIGEST_BYTES)

    def _corrupt(self, p: Path, why: str) -> None:
        report_corrupt(p, why)
        self._discard(p)

    def _discard(self, p: Path) -> None:
        try:
            p.unlink()
        except OSError:
            pass

    def _entries(self) -> list[tuple[float, int, Path]]:
        out = []
        if not self.dir.is_dir():
            return out
        for sub in os.scandir(self.dir):
            if not sub.is_dir():
                continue
            for e in os.scandir(sub.path):
                if e.name.endswith(".frame"):
                    try:
                        st = e.stat()
                    except OSError:
                        continue
                    out.append((st.st_mtime, st.st_size, Path(e.path)))
        return out

    def _account(self, added_bytes: int) -> None:
        if self._size_estimate is None:
            self._size_estimate = sum(size for _, size, _ in self._entries())
        else:
            self._size_estimate += added_bytes
        if self._size_estimate > self.budget_bytes:
            self.prune(int(self.budget_bytes * 0.8))

    def prune(self, target_bytes: int) -> int:
        """Delete least recently used entries until at most ``target_bytes`` remain; returns
        the bytes left."""
        entries = sorted(self._entries())
        total = sum(size for _, size, _ in entries)
        for _, size, p in entries:
            if total <= target_bytes:
                break
            self._discard(p)
            total -= size
        self._size_estimate = total
        return total
