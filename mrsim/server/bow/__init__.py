"""Bag-of-words place recognition in the manner of DBoW2 (Galvez-Lopez & Tardos, T-RO 2012).

One job per module:

- :mod:`.distances`: Hamming (uint64-packed popcount) and squared L2 distances of rows;
- :mod:`.kmeans`: k-means++ and Lloyd iterations at one node of the tree;
- :mod:`.vocabulary`: the :class:`Vocabulary` tree (training, descent, TF-IDF ``transform``);
- :mod:`.fileformat`: the ``.npz`` vocabulary file (header, checksum, 8-bit float centres);
- :mod:`.loading`: where a descriptor's vocabulary lives (shipped, else cached) and loading it;
- :mod:`.vector`: :class:`BowVector` and DBoW2's L1 score ``s(v, w) = 1 - |v - w|_1 / 2``;
- :mod:`.database`: :class:`BowDatabase`, the inverted index (word -> entries) a query reads;
- :mod:`.ranking`: the best entries of a query's scores, first;
- :mod:`.shortlist`: an optional bounded query over the rarest words' postings (off by default).

The names below are the package's API (``from mrsim.server.bow import ...``).
"""

from mrsim.server.bow.database import BowDatabase
from mrsim.server.bow.fileformat import FORMAT_VERSION, VocabularyError
from mrsim.server.bow.vector import BowVector, l1_score
from mrsim.server.bow.vocabulary import Vocabulary

__all__ = ["FORMAT_VERSION", "BowDatabase", "BowVector", "Vocabulary", "VocabularyError", "l1_score"]
