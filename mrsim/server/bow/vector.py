"""Sparse bag-of-words vectors and DBoW2's L1 similarity."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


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
