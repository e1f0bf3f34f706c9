"""``mrsim vocab build --descriptor NAME``: train a place-recognition vocabulary offline; and
:func:`ensure_vocabulary`, what ``mrsim run --build-vocab`` calls for a descriptor that ships
none (a plugin's, a ``torchscript:`` file's)."""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "vocab", help="bag-of-words vocabularies for place recognition",
        description="Bag-of-words vocabularies for place recognition.",
    )
    sub = parser.add_subparsers(dest="vocab_command", metavar="ACTION", required=True)
    build = sub.add_parser(
        "build", help="train a descriptor's vocabulary (deterministic)",
        description="Train a vocabulary on scikit-image sample images seen through random "
        "warps (never the test sequences). Without --out it goes to the cache "
        "($MRSIM_CACHE/vocab), where runs find it when no vocabulary is shipped.",
    )
    build.add_argument("--descriptor", required=True, metavar="NAME", help="e.g. orb256, brief256")
    build.add_argument("--out", type=Path, metavar="FILE.npz", help="write here instead of the cache")
    build.add_argument("--branching", type=int,
                       help="children per node (default 8 for binary, 10 for float descriptors)")
    build.add_argument("--depth", type=int,
                       help="tree levels (default 5 for binary, 4 for float descriptors)")
    build.add_argument("--views-per-image", type=int,
                       help="random views of each sample image (default 36)")
    build.add_argument("--seed", type=int, help="training seed (default 7)")
    build.set_defaults(func=_build)


def _build(args: argparse.Namespace) -> int:
    overrides = {
        name: getattr(args, name)
        for name in ("branching", "depth", "views_per_image", "seed")
        if getattr(args, name) is not None
    }
    print(build_into(args.descriptor, args.out, **overrides))
    return 0


def build_into(descriptor: str, out: Path | None = None, **overrides) -> str:
    """Train ``descriptor``'s vocabulary (default settings unless overridden) into ``out`` or
    the cache (keyed by a plugin's weights digest); returns the line saying what was written."""
    from mrsim.server.vocab_build import build_vocabulary, cache_path, default_settings

    settings = dataclasses.replace(default_settings(descriptor), **overrides)
    t0 = time.perf_counter()
    vocab = build_vocabulary(settings)
    path = vocab.save(out if out is not None else cache_path(settings.descriptor))
    return (f"wrote {path}: {vocab!r}, trained on {vocab.info['training_descriptors']} "
            f"descriptors from {vocab.info['training_images']} views in "
            f"{time.perf_counter() - t0:.1f} s")


def ensure_vocabulary(descriptor: str, *, build: bool, quiet: bool = False) -> None:
    """Before a run: the descriptor has a vocabulary (shipped or cached), or ``build`` makes
    one into the cache; else one VocabularyError naming the command that builds it."""
    from mrsim.server.bow.loading import load_vocabulary, vocabulary_path

    if vocabulary_path(descriptor) is None:
        if not build:
            load_vocabulary(descriptor)  # raises, naming `mrsim vocab build --descriptor ...`
        if not quiet:
            print(f"no vocabulary for descriptor '{descriptor}' yet: building it (--build-vocab)")
        line = build_into(descriptor)
        if not quiet:
            print(line)
