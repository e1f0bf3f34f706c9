"""Bag-of-words place recognition in the manner of DBoW2 (Galvez-Lopez & Tardos, T-RO 2012).

A :class:`Vocabulary` is a tree of cluster centres built by hierarchical k-means: ``branching``
children per node, ``depth`` levels, the leaves are the words. Packed binary descriptors are
clustered with Hamming distance and k-majority centres, float descriptors with L2 k-means; both
are seeded with k-means++. Each word carries an idf weight ``log(N_images / N_images_with_word)``.

``transform`` turns one image's descriptors into a sparse, L1-normalised TF-IDF
:class:`BowVector`; a :class:`BowDatabase` keeps an inverted index (word -> entries that hold it)
and scores a query with DBoW2's L1 score ``s(v, w) = 1 - |v - w|_1 / 2`` (in [0, 1]), touching
only the entries that share a word with the query.

Vocabularies are stored as ``.npz`` (no pickle) with a checksum that ``load`` verifies; float centres are
quantised to 8 bits per component (a SIFT vocabulary of 10^4 words takes ~1.2 MB).
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import zipfile
from collections import deque
from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mrsim.atomic import atomic_write
from mrsim.errors import MrsimError

FORMAT_VERSION = 1
_CHUNK_ROWS = 32768  # rows per distance block while training (bounds temporary memory)


class VocabularyError(MrsimError):
    """A vocabulary file that is missing, corrupt, or does not fit the descriptors given."""


# --------------------------------------------------------------------------------------------
# distances


def _to_u64(desc_u8: np.ndarray) -> np.ndarray:
    """(N, B) packed uint8 -> (N, ceil(B / 8)) uint64, zero padded: XOR + popcount 8 bytes at once."""
    desc_u8 = np.ascontiguousarray(desc_u8, dtype=np.uint8)
    pad = (-desc_u8.shape[1]) % 8
    if pad:
        desc_u8 = np.pad(desc_u8, ((0, 0), (0, pad)))
    return desc_u8.view(np.uint64)


if hasattr(np, "bitwise_count"):  # numpy >= 2.0

    def _popcount(x: np.ndarray) -> np.ndarray:
        return np.bitwise_count(x)

else:  # pragma: no cover - numpy 1.x
    _POPCOUNT8 = np.unpackbits(np.arange(256, dtype=np.uint8)[:, None], axis=1).sum(1).astype(np.uint8)

    def _popcount(x: np.ndarray) -> np.ndarray:
        return _POPCOUNT8[x.view(np.uint8)].reshape(x.shape + (x.itemsize,)).sum(-1)


def _hamming(a64: np.ndarray, b64: np.ndarray) -> np.ndarray:
    """Hamming distances (N, K) between uint64-packed rows ``a64`` (N, W) and ``b64`` (K, W)."""
    return _popcount(a64[:, None, :] ^ b64[None, :, :]).sum(axis=-1, dtype=np.int64)


def _sq_l2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Squared L2 distances (N, K) between float rows ``a`` (N, D) and ``b`` (K, D)."""
    d = (a * a).sum(1)[:, None] - 2.0 * (a @ b.T) + (b * b).sum(1)[None, :]
    return np.maximum(d, 0.0)


def _distances(x: np.ndarray, centres: np.ndarray, binary: bool) -> np.ndarray:
    """Distances (N, K), in blocks of rows; squared for L2 (k-means++ weights use them as D^2)."""
    fn = _hamming if binary else _sq_l2
    if len(x) <= _CHUNK_ROWS:
        return fn(x, centres)
    return np.concatenate([fn(x[i : i + _CHUNK_ROWS], centres) for i in range(0, len(x), _CHUNK_ROWS)])


# --------------------------------------------------------------------------------------------
# k-means at one node of the tree


def _kmeanspp(x: np.ndarray, k: int, binary: bool, rng: np.random.Generator) -> np.ndarray:
    """Indices of up to ``k`` distinct seeds chosen with D^2 weighting (Arthur & Vassilvitskii)."""
    seeds = [int(rng.integers(len(x)))]
    nearest = _distances(x, x[seeds], binary)[:, 0].astype(np.float64)
    for _ in range(1, k):
        weight = nearest**2 if binary else nearest  # L2 distances are already squared
        total = weight.sum()
        if total <= 0.0:  # every remaining point coincides with a seed
            break
        idx = int(rng.choice(len(x), p=weight / total))
        seeds.append(idx)
        nearest = np.minimum(nearest, _distances(x, x[idx : idx + 1], binary)[:, 0])
    return np.asarray(seeds)


def _centre_of(members: np.ndarray, bits: np.ndarray | None, binary: bool) -> np.ndarray:
    if binary:  # k-majority: a bit is set when more than half of the members set it
        ones = bits.sum(axis=0, dtype=np.int64)
        return np.packbits(2 * ones > len(bits))
    return members.mean(axis=0, dtype=np.float64).astype(np.float32)


def _kmeans(
    x: np.ndarray, x64: np.ndarray | None, k: int, binary: bool, rng: np.random.Generator, max_iter: int
) -> tuple[np.ndarray, np.ndarray]:
    """Cluster ``x``; returns (centres (C, B), labels (N,)) with ``C <= k`` non-empty clusters.

    The labels are the nearest centre of each row for the returned centres, so that descending
    the tree later reproduces the training partition exactly.
    """
    work = x64 if binary else x
    bits = np.unpackbits(x, axis=1) if binary else None
    centres = x[_kmeanspp(work, k, binary, rng)]
    labels = None
    for _ in range(max_iter):
        cw = _to_u64(centres) if binary else centres
        new = np.argmin(_distances(work, cw, binary), axis=1)
        if labels is not None and np.array_equal(new, labels):
            break
        labels = new
        keep = [c for c in range(len(centres)) if np.any(labels == c)]
        centres = np.stack(
            [
                _centre_of(x[labels == c], bits[labels == c] if binary else None, binary)
                for c in keep
            ]
        )
    cw = _to_u64(centres) if binary else centres
    labels = np.argmin(_distances(work, cw, binary), axis=1)
    used = np.unique(labels)
    remap = np.full(len(centres), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return centres[used], remap[labels]


# --------------------------------------------------------------------------------------------
# bag-of-words vectors


@dataclass(frozen=True)
class BowVector:
    """A sparse TF-IDF vector: sorted unique ``word_ids`` (int32) and L1-normalised ``weights``."""

    word_ids: np.ndarray
    weights: np.ndarray

    def __len__(self) -> int:
        return int(self.word_ids.shape[0])


def l1_score(a: BowVector, b: BowVector) -> float:
    """DBoW2's L1 similarity ``1 - |a - b|_1 / 2`` of two L1-normalised vectors, in [0, 1]."""
    _, ia, ib = np.intersect1d(a.word_ids, b.word_ids, assume_unique=True, return_indices=True)
    return float(np.minimum(a.weights[ia], b.weights[ib]).sum())


# --------------------------------------------------------------------------------------------
# the vocabulary tree


class Vocabulary:
    """A hierarchical k-means vocabulary tree with idf weights.

    Node 0 is the root (no centre); ``children[n]`` lists node ``n``'s children (-1 padded);
    ``word_of_node[n]`` is the word id of a leaf, -1 for inner nodes. Build one with
    :meth:`train` or :meth:`load`.
    """

    def __init__(
        self,
        *,
        binary: bool,
        branching: int,
        depth: int,
        centres: np.ndarray,
        children: np.ndarray,
        word_of_node: np.ndarray,
        idf: np.ndarray,
        info: dict | None = None,
    ):
        self.binary = bool(binary)
        self.branching = int(branching)
        self.depth = int(depth)
        if self.binary:
            self.centres = np.ascontiguousarray(centres, dtype=np.uint8)
        else:  # float centres live at the precision they are stored in: 8 bits per component
            code, lo, step = centres if isinstance(centres, tuple) else _quantise(centres)
            self._quantised = (code, lo, step)
            self.centres = lo[None, :] + code.astype(np.float32) * step[None, :]
        self.children = np.ascontiguousarray(children, dtype=np.int32)
        self.word_of_node = np.ascontiguousarray(word_of_node, dtype=np.int32)
        self.idf = np.ascontiguousarray(idf, dtype=np.float64)
        self.info = dict(info or {})
        self._centres64 = _to_u64(self.centres) if self.binary else None
        self._sqnorm = None if self.binary else (self.centres * self.centres).sum(1)
        self._descent_tables = None  # built by _descent() on first lookup
        self._checksum: str | None = None

    # ---------------------------------------------------------------- properties

    @property
    def n_words(self) -> int:
        return int(self.idf.shape[0])

    @property
    def n_nodes(self) -> int:
        return int(self.children.shape[0])

    @property
    def row_width(self) -> int:
        """Bytes per packed binary descriptor, or components per float descriptor."""
        return int(self.centres.shape[1])

    @property
    def checksum(self) -> str:
        """SHA-256 of the vocabulary's arrays as stored (the checksum its file carries)."""
        if self._checksum is None:
            self._checksum = json.loads(str(self.to_arrays()["header"]))["sha256"]
        return self._checksum

    def __repr__(self) -> str:
        kind = f"binary {8 * self.row_width} bit" if self.binary else f"float {self.row_width}-D"
        return (
            f"Vocabulary({kind}, k={self.branching}, L={self.depth}, {self.n_words} words)"
        )

    # ---------------------------------------------------------------- training

    @classmethod
    def train(
        cls,
        descriptors: Sequence[np.ndarray],
        *,
        binary: bool,
        branching: int = 10,
        depth: int = 4,
        rng: np.random.Generator,
        max_iter: int = 15,
        info: dict | None = None,
    ) -> Vocabulary:
        """Build a vocabulary from training images' descriptors.

        Args:
            descriptors: one array per training image (the idf counts images): (N_i, B) packed
                uint8 when ``binary``, else (N_i, D) float32.
            branching: children per node (k); depth: levels below the root (L); the
                vocabulary has at most ``branching ** depth`` words.
            rng: the only source of randomness (k-means++ seeding).
            max_iter: Lloyd iterations per node at most.
            info: free metadata stored with the vocabulary (descriptor name, training set).
        """
        if branching < 2:
            raise ValueError(f"branching must be >= 2, got {branching}")
        if not 1 <= depth <= 8:
            raise ValueError(f"depth must be within 1..8, got {depth}")
        per_image = [_check_rows(d, binary, None) for d in descriptors]
        per_image = [d for d in per_image if len(d)]
        if not per_image:
            raise ValueError("no training descriptors")
        width = per_image[0].shape[1]
        if any(d.shape[1] != width for d in per_image):
            raise ValueError("training descriptors differ in width")
        x = np.concatenate(per_image)
        x64 = _to_u64(x) if binary else None

        centres: list[np.ndarray] = [np.zeros(width, dtype=x.dtype)]  # the root has none
        children: list[list[int]] = [[]]
        level: list[int] = [0]
        queue = deque([(0, np.arange(len(x)))])  # breadth first: node ids grow level by level
        while queue:
            node, rows = queue.popleft()
            if level[node] >= depth or len(rows) < 2:
                continue
            sub = x[rows]
            if len(rows) <= branching:  # DBoW2: few rows -> one child per distinct row
                node_centres, labels = _distinct_rows(sub)
            else:
                node_centres, labels = _kmeans(
                    sub, x64[rows] if binary else None, branching, binary, rng, max_iter
                )
            if len(node_centres) < 2:  # identical rows: the node stays a leaf
                continue
            for c in range(len(node_centres)):
                child = len(centres)
                centres.append(node_centres[c])
                children.append([])
                level.append(level[node] + 1)
                children[node].append(child)
                queue.append((child, rows[labels == c]))

        n_nodes = len(centres)
        table = np.full((n_nodes, branching), -1, dtype=np.int32)
        for n, ch in enumerate(children):
            table[n, : len(ch)] = ch
        leaves = np.flatnonzero(table[:, 0] < 0)
        word_of_node = np.full(n_nodes, -1, dtype=np.int32)
        word_of_node[leaves] = np.arange(len(leaves), dtype=np.int32)
        dtype = np.uint8 if binary else np.float32
        vocab = cls(
            binary=binary,
            branching=branching,
            depth=depth,
            centres=np.stack(centres).astype(dtype),
            children=table,
            word_of_node=word_of_node,
            idf=np.zeros(len(leaves)),
            info=info,
        )
        # idf from the tree as stored: document frequency of each word over the training images
        doc_freq = np.zeros(len(leaves), dtype=np.int64)
        for d in per_image:
            doc_freq[np.unique(vocab.words(d))] += 1
        vocab.idf = np.log(len(per_image) / np.maximum(doc_freq, 1))
        vocab.info.setdefault("training_images", len(per_image))
        vocab.info.setdefault("training_descriptors", len(x))
        return vocab

    # ---------------------------------------------------------------- lookup

    def words(self, descriptors: np.ndarray) -> np.ndarray:
        """Word id (N,) int32 of each descriptor: descend the tree, all rows at once.

        Uses the descent tables of :meth:`_descent`: a leaf is its own (only) child, so every
        row takes ``depth`` steps with no masking, and a missing child costs a penalty larger
        than any distance. Ties go to the lower child index, as ``argmin`` does.
        """
        desc = _check_rows(descriptors, self.binary, self.row_width)
        child, penalty = self._descent()
        rows = np.zeros(len(desc), dtype=np.intp)  # current node of each descriptor
        if self.binary:
            query = _to_u64(desc)[:, None, :]
            for _ in range(self.depth):
                ch = child[rows]
                bits = _popcount(query ^ self._centres64[ch])  # (N, k, W) uint8
                dist = penalty[rows] + bits[..., 0]
                for w in range(1, bits.shape[-1]):
                    dist += bits[..., w]
                rows = np.take_along_axis(ch, np.argmin(dist, axis=1)[:, None], axis=1)[:, 0]
        else:  # |c|^2 - 2 c.q ranks the children like |c - q|^2
            query = desc[:, :, None]
            for _ in range(self.depth):
                ch = child[rows]
                dot = np.matmul(self.centres[ch], query)[..., 0]
                dist = penalty[rows] + self._sqnorm[ch] - 2.0 * dot
                rows = np.take_along_axis(ch, np.argmin(dist, axis=1)[:, None], axis=1)[:, 0]
        return self.word_of_node[rows]

    def _descent(self) -> tuple[np.ndarray, np.ndarray]:
        """(child (nodes, k) intp, penalty (nodes, k)): -1 children point to their own node
        with a penalty above any distance; a leaf's children are all itself (column 0 free)."""
        if self._descent_tables is None:
            ch = self.children.astype(np.intp)
            missing = ch < 0
            own = np.broadcast_to(np.arange(len(ch))[:, None], ch.shape)
            child = np.where(missing, own, ch)
            big = 1 << 20 if self.binary else np.inf
            penalty = np.where(missing, big, 0).astype(np.int32 if self.binary else np.float64)
            penalty[missing.all(axis=1), 0] = 0  # a leaf stays where it is
            self._descent_tables = (child, penalty)
        return self._descent_tables

    def transform(self, descriptors: np.ndarray) -> BowVector:
        """One image's descriptors -> sparse L1-normalised TF-IDF :class:`BowVector`."""
        if len(descriptors) == 0:
            return BowVector(np.zeros(0, np.int32), np.zeros(0))
        ids, counts = np.unique(self.words(descriptors), return_counts=True)
        weights = counts * self.idf[ids]
        keep = weights > 0.0  # words seen in every training image carry no information
        ids, weights = ids[keep], weights[keep]
        total = weights.sum()
        return BowVector(ids.astype(np.int32), weights / total if total > 0 else weights)

    # ---------------------------------------------------------------- files

    def to_arrays(self) -> dict[str, np.ndarray]:
        """The vocabulary as plain arrays (a JSON header included), for ``.npz`` files and caches.

        Float centres are stored as uint8 codes with a per-component offset and step.
        """
        arrays = {"children": self.children, "word_of_node": self.word_of_node, "idf": self.idf}
        if self.binary:
            arrays["centres"] = self.centres
        else:
            code, lo, step = self._quantised
            arrays.update(centres=code, centres_lo=lo, centres_step=step)
        header = {
            "format_version": FORMAT_VERSION,
            "binary": self.binary,
            "branching": self.branching,
            "depth": self.depth,
            "info": self.info,
            "sha256": _digest(arrays),
        }
        return {"header": np.array(json.dumps(header, sort_keys=True)), **arrays}

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], source: str = "arrays") -> Vocabulary:
        """Rebuild from :meth:`to_arrays`, verifying version and checksum (VocabularyError)."""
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
        if header.get("sha256") != _digest(data):
            raise VocabularyError(f"{source} is corrupt (checksum mismatch)")
        if not header["binary"]:
            data["centres"] = (data["centres"], data.pop("centres_lo"), data.pop("centres_step"))
        return cls(
            binary=header["binary"],
            branching=header["branching"],
            depth=header["depth"],
            info=header.get("info"),
            **data,
        )

    def save(self, path: str | os.PathLike) -> Path:
        """Write the vocabulary as a compressed ``.npz`` atomically (temp file + rename)."""
        path = Path(path)
        buf = io.BytesIO()
        np.savez_compressed(buf, **self.to_arrays())
        atomic_write(path, lambda fh: fh.write(buf.getvalue()))
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> Vocabulary:
        """Read and verify a vocabulary written by :meth:`save`; a bad file is a VocabularyError."""
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as npz:
                arrays = {k: npz[k] for k in npz.files}
        except FileNotFoundError:
            raise VocabularyError(f"vocabulary file {path} does not exist") from None
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
            raise VocabularyError(f"vocabulary file {path} cannot be read ({exc})") from None
        return cls.from_arrays(arrays, source=f"vocabulary file {path}")


_ARRAY_NAMES = ("centres", "children", "word_of_node", "idf")
_QUANT_NAMES = ("centres_lo", "centres_step")


def _quantise(centres: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Float rows -> (uint8 codes, per-component offset, step): 256 levels over each range."""
    x = np.asarray(centres, dtype=np.float32)
    lo = x.min(axis=0)
    span = x.max(axis=0) - lo
    step = np.where(span > 0, span / 255.0, 1.0).astype(np.float32)
    code = np.clip(np.rint((x - lo) / step), 0, 255).astype(np.uint8)
    return code, lo.astype(np.float32), step


def _digest(arrays: dict[str, np.ndarray]) -> str:
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}:{a.dtype.str}:{a.shape}".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _check_rows(desc: np.ndarray, binary: bool, width: int | None) -> np.ndarray:
    desc = np.asarray(desc)
    if desc.ndim != 2:
        raise ValueError(f"descriptors must be a 2-D array, got shape {desc.shape}")
    if binary and desc.dtype != np.uint8:
        raise ValueError(f"binary descriptors must be packed uint8 rows, got {desc.dtype}")
    if not binary and not np.issubdtype(desc.dtype, np.floating):
        raise ValueError(f"float descriptors must be float32 rows, got {desc.dtype}")
    if width is not None and desc.shape[1] != width:
        raise ValueError(f"descriptors have width {desc.shape[1]}, the vocabulary expects {width}")
    return np.ascontiguousarray(desc) if binary else np.ascontiguousarray(desc, dtype=np.float32)


def _distinct_rows(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unique rows in first-seen order, and each row's index into them."""
    _, first, inverse = np.unique(x, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return x[first[order]], rank[inverse.reshape(-1)]


# --------------------------------------------------------------------------------------------
# the database with its inverted index


class _Growable:
    """A 1-D array with amortised O(1) appends of whole chunks."""

    __slots__ = ("data", "size")

    def __init__(self, dtype) -> None:
        self.data = np.empty(1024, dtype=dtype)
        self.size = 0

    def extend(self, values: np.ndarray) -> None:
        n = self.size + len(values)
        if n > len(self.data):
            grown = np.empty(max(n, 2 * len(self.data)), dtype=self.data.dtype)
            grown[: self.size] = self.data[: self.size]
            self.data = grown
        self.data[self.size:n] = values
        self.size = n

    def view(self) -> np.ndarray:
        return self.data[: self.size]

    def clear(self) -> None:
        self.size = 0


class BowDatabase:
    """Entries (any hashable key, e.g. ``(robot, kf_id)``) indexed by word for fast queries.

    The inverted index is a CSR table (word -> entries, weights) plus a small append buffer of
    the latest entries; the buffer is merged into the table in O(postings) once it holds
    ``merge_postings`` postings. An add is a few array appends, a query reads only the
    postings of its own words (plus the buffer), so neither loops in Python over words.
    """

    def __init__(self, merge_postings: int = 50_000) -> None:
        self._keys: list[Hashable] = []
        self._index_of: dict[Hashable, int] = {}
        self._merge_postings = int(merge_postings)
        self._ptr = np.zeros(1, dtype=np.int64)  # CSR row pointers, one row per word id
        self._entry = np.zeros(0, dtype=np.int32)  # 32-bit: memory traffic is a query's cost
        self._weight = np.zeros(0, dtype=np.float32)
        self._buf_word = _Growable(np.int32)
        self._buf_entry = _Growable(np.int32)
        self._buf_weight = _Growable(np.float32)

    def __len__(self) -> int:
        return len(self._keys)

    def __contains__(self, key: Hashable) -> bool:
        return key in self._index_of

    def add(self, entry_key: Hashable, bow: BowVector) -> None:
        if entry_key in self._index_of:
            raise ValueError(f"entry {entry_key!r} is already in the database")
        entry = len(self._keys)
        self._keys.append(entry_key)
        self._index_of[entry_key] = entry
        n = len(bow.word_ids)
        self._buf_word.extend(bow.word_ids.astype(np.int32, copy=False))
        self._buf_entry.extend(np.full(n, entry, dtype=np.int32))
        self._buf_weight.extend(bow.weights.astype(np.float32))
        if self._buf_word.size >= self._merge_postings:
            self._merge()

    def _merge(self) -> None:
        """Fold the buffer into the CSR table; each word keeps its entries in insertion order."""
        words = self._buf_word.view()
        if not len(words):
            return
        n_rows = max(len(self._ptr) - 1, int(words.max()) + 1)
        old_counts = np.diff(self._ptr)
        old_counts = np.pad(old_counts, (0, n_rows - len(old_counts)))
        new_counts = np.bincount(words, minlength=n_rows)
        ptr = np.zeros(n_rows + 1, dtype=np.int64)
        np.cumsum(old_counts + new_counts, out=ptr[1:])
        nnz = int(ptr[-1])
        entry = np.empty(nnz, dtype=np.int32)
        weight = np.empty(nnz, dtype=np.float32)
        # old postings: same offset within their row
        old_rows = np.repeat(np.arange(n_rows), old_counts)
        old_pos = ptr[old_rows] + (np.arange(len(old_rows)) - np.repeat(self._ptr[:-1], np.diff(self._ptr))
                                   if len(old_rows) else 0)
        entry[old_pos] = self._entry
        weight[old_pos] = self._weight
        # buffered postings: after the old ones of their row, in insertion order
        order = np.argsort(words, kind="stable")
        w_sorted = words[order]
        first_of_word = np.concatenate([[0], np.cumsum(new_counts)])[w_sorted]
        rank = np.arange(len(order)) - first_of_word
        pos = ptr[w_sorted] + old_counts[w_sorted] + rank
        entry[pos] = self._buf_entry.view()[order]
        weight[pos] = self._buf_weight.view()[order]
        self._ptr, self._entry, self._weight = ptr, entry, weight
        for b in (self._buf_word, self._buf_entry, self._buf_weight):
            b.clear()

    def _scores(self, bow: BowVector) -> np.ndarray:
        """DBoW2's L1 score of every entry: sum over shared words of min(v_w, q_w)."""
        total = np.zeros(len(self._keys), dtype=np.float64)
        q_words = bow.word_ids.astype(np.int64)
        q_weights = bow.weights.astype(np.float32)
        if not len(q_words):
            return total
        n_rows = len(self._ptr) - 1
        inside = q_words < n_rows
        w, v = q_words[inside], q_weights[inside]
        starts = self._ptr[w]
        lens = self._ptr[w + 1] - starts
        n = int(lens.sum())
        if n:
            offsets = np.repeat(starts - (np.cumsum(lens) - lens), lens) + np.arange(n)
            total += np.bincount(self._entry[offsets],
                                 weights=np.minimum(self._weight[offsets], np.repeat(v, lens)),
                                 minlength=len(total))
        bw = self._buf_word.view()
        if len(bw):
            dense = np.zeros(max(int(q_words.max()), int(bw.max())) + 1, dtype=np.float32)
            dense[q_words] = q_weights
            contrib = np.minimum(self._buf_weight.view(), dense[bw])
            total += np.bincount(self._buf_entry.view(), weights=contrib, minlength=len(total))
        return total

    def postings_read(self, bow: BowVector) -> int:
        """How many postings a query of ``bow`` reads (its cost; for benchmarks)."""
        q_words = bow.word_ids.astype(np.int64)
        w = q_words[q_words < len(self._ptr) - 1]
        in_table = int((self._ptr[w + 1] - self._ptr[w]).sum())
        return in_table + int(np.isin(self._buf_word.view(), q_words).sum())

    def query(
        self,
        bow: BowVector,
        top_k: int,
        *,
        exclude: Callable[[Hashable], bool] | None = None,
        min_score: float = 0.0,
    ) -> list[tuple[Hashable, float]]:
        """The ``top_k`` best entries with L1 score >= ``min_score``, best first.

        Only entries sharing at least one word with ``bow`` can score above 0. ``exclude(key)``
        drops entries (e.g. the robot's own recent keyframes); ties keep insertion order.
        """
        if top_k <= 0 or not self._keys:
            return []
        total = self._scores(bow)
        result: list[tuple[Hashable, float]] = []
        for i in _best_first(total, min_score, top_k):
            key = self._keys[i]
            if exclude is not None and exclude(key):
                continue
            result.append((key, float(total[i])))
            if len(result) == top_k:
                break
        return result


def _best_first(total: np.ndarray, min_score: float, top_k: int):
    """Indices of entries with a score > 0 and >= ``min_score``, best first (ties: lower index).

    Sorts only a short head (argpartition) and the rest only if the caller reads past it,
    e.g. when ``exclude`` drops many entries.
    """
    live = np.flatnonzero((total > 0.0) & (total >= min_score))
    if not len(live):
        return
    scores = total[live]
    head = min(len(live), 4 * top_k + 16)
    if head < len(live):
        cut = -np.partition(-scores, head - 1)[head - 1]
        first = live[scores >= cut]  # the head, with every entry tied at its last score
    else:
        first = live
    order = first[np.lexsort((first, -total[first]))]
    yield from order.tolist()
    if len(first) < len(live):
        seen = np.zeros(len(total), dtype=bool)
        seen[first] = True
        rest = live[~seen[live]]
        yield from rest[np.lexsort((rest, -total[rest]))].tolist()
