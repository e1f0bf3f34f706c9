"""The central server's algorithms and its SimPy process.

Pure modules: :mod:`.bow` (a package: vocabulary tree, its file format, BoW vectors, the
inverted-index database),
:mod:`.vocab_build` (offline vocabulary training; finding a descriptor's vocabulary),
:mod:`.verify` (descriptor matching + PnP-RANSAC loop verification), :mod:`.posegraph`
(the multi-robot gtsam pose graph) and :mod:`.pcm` (pairwise consistency maximisation).
:mod:`.process` sequences them in simulated time. Nothing heavy is imported here.
"""
