"""The vocabulary tree, in the manner of DBoW2 (Galvez-Lopez & Tardos, T-RO 2012).

A :class:`Vocabulary` is a tree of cluster centres built by hierarchical k-means: ``branching``
children per node, ``depth`` levels, the leaves are the words. Packed binary descriptors are
clustered with Hamming distance and k-majority centres, float descriptors with L2 k-means; both
are seeded with k-means++. Each word carries an idf weight ``log(N_images / N_images_with_word)``.
``transform`` turns one image's descriptors into a sparse, L1-normalised TF-IDF
:class:`~mrsim.server.bow.vector.BowVector`. Files: :mod:`mrsim.server.bow.fileformat`.
"""

from __future__ import annotations

import json
import os
from collections import deque
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from mrsim.server.bow import fileformat
from mrsim.server.bow.distances import popcount, to_u64
from mrsim.server.bow.kmeans import distinct_rows, kmeans
from mrsim.server.bow.vector import BowVector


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
            code, lo, step = centres if isinstance(centres, tuple) else fileformat.quantise(centres)
            self._quantised = (code, lo, step)
            self.centres = lo[None, :] + code.astype(np.float32) * step[None, :]
        self.children = np.ascontiguousarray(children, dtype=np.int32)
        self.word_of_node = np.ascontiguousarray(word_of_node, dtype=np.int32)
        self.idf = np.ascontiguousarray(idf, dtype=np.float64)
        self.info = dict(info or {})
        self._centres64 = to_u64(self.centres) if self.binary else None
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
        x64 = to_u64(x) if binary else None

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
                node_centres, labels = distinct_rows(sub)
            else:
                node_centres, labels = kmeans(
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
            query = to_u64(desc)[:, None, :]
            for _ in range(self.depth):
                ch = child[rows]
                bits = popcount(query ^ self._centres64[ch])  # (N, k, W) uint8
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

    def _fields(self) -> dict:
        centres = self.centres if self.binary else self._quantised
        return dict(binary=self.binary, branching=self.branching, depth=self.depth, info=self.info,
                    centres=centres, children=self.children, word_of_node=self.word_of_node,
                    idf=self.idf)

    def to_arrays(self) -> dict[str, np.ndarray]:
        """The vocabulary as plain arrays (a JSON header included), for ``.npz`` files and caches.

        Float centres are stored as uint8 codes with a per-component offset and step.
        """
        return fileformat.encode(**self._fields())

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], source: str = "arrays") -> Vocabulary:
        """Rebuild from :meth:`to_arrays`, verifying version and checksum (VocabularyError)."""
        return cls(**fileformat.decode(arrays, source))

    def save(self, path: str | os.PathLike) -> Path:
        """Write the vocabulary as a compressed ``.npz`` atomically (temp file + rename)."""
        return fileformat.write_npz(path, self.to_arrays())

    @classmethod
    def load(cls, path: str | os.PathLike) -> Vocabulary:
        """Read and verify a vocabulary written by :meth:`save`; a bad file is a VocabularyError."""
        return cls.from_arrays(fileformat.read_npz(path), source=f"vocabulary file {Path(path)}")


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

