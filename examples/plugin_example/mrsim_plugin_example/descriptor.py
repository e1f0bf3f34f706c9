"""rp64sift: a 64-bit binary code of SIFT by random projection (Charikar's sign hashing).

Each L2-normalised 128-D SIFT descriptor is multiplied by a fixed 64 x 128 Gaussian matrix
(drawn once from a fixed seed: the matrix is part of the descriptor's definition) and the signs
are packed into 8 bytes: Hamming distance then estimates the angle between the SIFT vectors.
"""

from __future__ import annotations

import numpy as np

from descriptors import Descriptor
from descriptors.classical import SiftDescriptor
from descriptors.cnn import pack_signs
from descriptors.plugins import DescriptorPlugin

BITS = 64
SEED = 20261217


class RandomProjectionSift(Descriptor):
    bits = BITS
    dims = BITS
    binary = True

    def __init__(self) -> None:
        self.sift = SiftDescriptor()
        self.projection = np.random.default_rng(SEED).standard_normal((BITS, 128)).astype(np.float32)

    def compute(self, image, keypoints_xy):
        kept, desc = self.sift.compute(image, keypoints_xy)
        unit = desc / np.maximum(np.linalg.norm(desc, axis=1, keepdims=True), 1e-12)
        return kept, pack_signs(unit @ self.projection.T)


PLUGIN = DescriptorPlugin(
    RandomProjectionSift, bits=BITS, binary=True, version="1",
    summary="random-projection 64-bit sign code of SIFT (example plugin)",
)
