"""BoW vectors remembered across runs: a keyframe's vector depends only on its descriptors and
the vocabulary, so a warm run reads it instead of descending the vocabulary tree again.

:class:`BowMemo` stands in for a :class:`~mrsim.server.bow.Vocabulary` (every attribute is the
vocabulary's) whose :meth:`~BowMemo.transform` looks the descriptors up by a digest of their
bytes first. The result is the one ``Vocabulary.transform`` returns, bit for bit: a hit is the
vector that call computed in an earlier run, stored raw. Lossy compression or any other change
of the descriptors changes the digest, so it can never return another image's vector.

The vectors of one run's feature stores are one cache entry (``$MRSIM_CACHE/bow``), keyed by
the vocabulary's checksum and the stores' identities; :meth:`~BowMemo.save` rewrites it, with
the new vectors added, only when the run computed any.
"""

from __future__ import annotations

import hashlib

import numpy as np

from mrsim.cache import ArrayCache
from mrsim.server.bow import BowVector, Vocabulary

MEMO_VERSION = 1
DIGEST_BYTES = 16


def descriptor_digest(descriptors: np.ndarray) -> bytes:
    """16 bytes naming one image's descriptors (dtype, shape and content)."""
    d = np.ascontiguousarray(descriptors)
    h = hashlib.blake2b(f"{d.dtype.str}{d.shape}".encode(), digest_size=DIGEST_BYTES)
    h.update(d.data)
    return h.digest()


class BowMemo:
    """A vocabulary whose ``transform`` remembers (and persists) what it computed."""

    def __init__(self, vocabulary: Vocabulary, key: dict | None = None,
                 cache: ArrayCache | None = None):
        self.vocabulary = vocabulary
        self._key = key
        self._cache = cache if key is not None else None
        self._index: dict[bytes, int] = {}
        self._vectors: list[BowVector] = []
        self._loaded = 0  # how many vectors came from the cache
        self.hits = 0
        if self._cache is not None:
            self._load()

    @classmethod
    def for_stores(cls, vocabulary: Vocabulary, stores, cache: ArrayCache | None = None) -> BowMemo:
        """The memo of a run whose robots read features from ``stores`` (FeatureStore)."""
        identities = sorted({repr(sorted(s.identity().items())) for s in stores})
        key = {"v": MEMO_VERSION, "vocab": vocabulary.checksum, "stores": identities}
        return cls(vocabulary, key, cache or ArrayCache("bow"))

    def __getattr__(self, name):  # everything else is the vocabulary's
        return getattr(self.vocabulary, name)

    def __len__(self) -> int:
        return len(self._vectors)

    def transform(self, descriptors: np.ndarray) -> BowVector:
        """``Vocabulary.transform(descriptors)``, from memory when these descriptors were seen."""
        if len(descriptors) == 0:
            return self.vocabulary.transform(descriptors)
        digest = descriptor_digest(descriptors)
        i = self._index.get(digest)
        if i is not None:
            self.hits += 1
            return self._vectors[i]
        bow = self.vocabulary.transform(descriptors)
        self._index[digest] = len(self._vectors)
        self._vectors.append(bow)
        return bow

    # ---------------------------------------------------------------- persistence

    def _load(self) -> None:
        arrays = self._cache.get(self._key)
        if arrays is None:
            return
        digests, lengths = arrays["digests"], arrays["lengths"]
        ends = np.cumsum(lengths)
        if len(digests) != len(lengths) or (len(ends) and (
                ends[-1] != len(arrays["word_ids"]) or ends[-1] != len(arrays["weights"]))):
            return  # inconsistent: recomputed (the checksum makes this a bug, not corruption)
        words, weights = arrays["word_ids"], arrays["weights"]
        starts = ends - lengths
        for i, (d, a, b) in enumerate(zip(digests, starts.tolist(), ends.tolist())):
            self._index[d.tobytes()] = i
            self._vectors.append(BowVector(words[a:b], weights[a:b]))
        self._loaded = len(self._vectors)

    def save(self) -> bool:
        """Write the memo when this run added vectors; True when it wrote."""
        if self._cache is None or len(self._vectors) == self._loaded:
            return False
        digests = np.empty((len(self._vectors), DIGEST_BYTES), np.uint8)
        for d, i in self._index.items():
            digests[i] = np.frombuffer(d, np.uint8)
        self._cache.put(self._key, {
            "digests": digests,
            "lengths": np.array([len(v) for v in self._vectors], np.int64),
            "word_ids": np.concatenate([v.word_ids for v in self._vectors]).astype(np.int32),
            "weights": np.concatenate([v.weights for v in self._vectors]).astype(np.float64),
        })
        self._loaded = len(self._vectors)
        return True
