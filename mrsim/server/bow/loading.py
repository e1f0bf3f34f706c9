"""Where a descriptor's vocabulary lives and how a run loads it: the shipped file
(``mrsim/server/vocab/NAME.npz``), else the one ``mrsim vocab build`` put in ``$MRSIM_CACHE``.

Run-time code loads vocabularies from here; training them is ``mrsim.server.vocab_build``.
"""

from __future__ import annotations

from pathlib import Path

from mrsim.server.bow.fileformat import FORMAT_VERSION, VocabularyError
from mrsim.server.bow.vocabulary import Vocabulary

SHIPPED_DIR = Path(__file__).resolve().parents[1] / "vocab"



def shipped_path(descriptor_name: str) -> Path:
    return SHIPPED_DIR / f"{descriptor_name}.npz"


def cache_path(descriptor_name: str) -> Path:
    """Where ``mrsim vocab build`` keeps a descriptor's vocabulary in ``$MRSIM_CACHE``."""
    from mrsim.cache import cache_root, key_digest

    key = {"descriptor": descriptor_name, "format_version": FORMAT_VERSION}
    plugin_digest = _plugin_digest(descriptor_name)
    if plugin_digest is not None:  # issue 17: a plugin's vocabulary follows its weights
        key["weights"] = plugin_digest
    d = key_digest(key)
    return cache_root() / "vocab" / d[:2] / f"{d}.npz"


def _plugin_digest(descriptor_name: str) -> str | None:
    """The digest of a plugin or ``torchscript:`` descriptor's package version and weights
    (None for the built-in descriptors, whose cache keys stay as they were)."""
    import descriptors
    from descriptors.errors import DescriptorError

    try:
        return descriptors.default_registry().info(descriptor_name).digest
    except DescriptorError:
        return None


def vocabulary_path(descriptor_name: str) -> Path | None:
    """The file :func:`load_vocabulary` reads: the shipped one, else the cached one."""
    for path in (shipped_path(descriptor_name), cache_path(descriptor_name)):
        if path.is_file():
            return path
    return None


def vocabulary_token(descriptor_name: str) -> str | None:
    """Digest of the vocabulary file a run of this descriptor reads (None when there is none),
    so a sweep never reuses runs made with another vocabulary."""
    from mrsim.cache import file_token

    path = vocabulary_path(descriptor_name)
    return None if path is None else file_token(path)


def load_vocabulary(descriptor_name: str) -> Vocabulary:
    """The shipped vocabulary of a descriptor, else the cached one; else a VocabularyError."""
    path = vocabulary_path(descriptor_name)
    if path is None:
        raise VocabularyError(
            f"no vocabulary for descriptor '{descriptor_name}': build it with "
            f"`mrsim vocab build --descriptor {descriptor_name}`"
        )
    vocab = Vocabulary.load(path)
    trained_for = vocab.info.get("descriptor")
    if trained_for != descriptor_name:
        raise VocabularyError(
            f"vocabulary file {path} was trained for descriptor '{trained_for}', "
            f"not '{descriptor_name}'"
        )
    return vocab
