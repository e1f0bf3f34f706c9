"""Bag-of-words vocabulary, database and the shipped vocabularies."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mrsim.server.bow import distances as bow_distances
from mrsim.server import vocab_build
from mrsim.server.bow import loading
from mrsim.server.bow import BowDatabase, BowVector, Vocabulary, VocabularyError, l1_score



def _flip(desc: np.ndarray, p: float, rng) -> np.ndarray:
    bits = np.unpackbits(desc, axis=1)
    return np.packbits(bits ^ (rng.random(bits.shape) < p), axis=1)


def _binary_images(rng, n_images=40, n_desc=200, n_protos=400):
    """Images drawing descriptors from shared prototypes, with bit noise."""
    protos = rng.integers(0, 256, size=(n_protos, 32), dtype=np.uint8)
    return protos, [_flip(protos[rng.integers(0, n_protos, n_desc)], 0.03, rng) for _ in range(n_images)]


def _float_images(rng, n_images=30, n_desc=150, n_protos=300):
    protos = rng.normal(size=(n_protos, 16)).astype(np.float32)
    return protos, [
        (protos[rng.integers(0, n_protos, n_desc)] + rng.normal(0, 0.05, (n_desc, 16))).astype(np.float32)
        for _ in range(n_images)
    ]


@pytest.fixture(scope="module")
def binary_vocab():
    rng = np.random.default_rng(0)
    protos, images = _binary_images(rng)
    return protos, images, Vocabulary.train(images, binary=True, branching=6, depth=3, rng=np.random.default_rng(1))


def _naive_word(vocab: Vocabulary, row: np.ndarray) -> int:
    node = 0
    while vocab.children[node, 0] >= 0:
        kids = [c for c in vocab.children[node] if c >= 0]
        if vocab.binary:
            dist = [np.unpackbits(row ^ vocab.centres[c]).sum() for c in kids]
        else:
            dist = [np.sum((row.astype(np.float64) - vocab.centres[c]) ** 2) for c in kids]
        node = kids[int(np.argmin(dist))]
    return int(vocab.word_of_node[node])


# ------------------------------------------------------------------------------------------
# distances and training


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 20), st.integers(1, 12), st.sampled_from([8, 16, 32, 61]), st.integers(0, 2**32 - 1))
def test_hamming_agrees_with_the_descriptors_package(n_a, n_b, n_bytes, seed):
    from descriptors import hamming_distances

    rng = np.random.default_rng(seed)
    a = rng.integers(0, 256, (n_a, n_bytes), dtype=np.uint8)
    b = rng.integers(0, 256, (n_b, n_bytes), dtype=np.uint8)
    ours = bow_distances.hamming(bow_distances.to_u64(a), bow_distances.to_u64(b))
    np.testing.assert_array_equal(ours, hamming_distances(a, b))


def test_training_is_deterministic(binary_vocab):
    _, images, vocab = binary_vocab
    again = Vocabulary.train(images, binary=True, branching=6, depth=3, rng=np.random.default_rng(1))
    for name, arr in vocab.to_arrays().items():
        np.testing.assert_array_equal(arr, again.to_arrays()[name], err_msg=name)
    other = Vocabulary.train(images, binary=True, branching=6, depth=3, rng=np.random.default_rng(2))
    assert not np.array_equal(other.centres, vocab.centres)


def test_tree_shape(binary_vocab):
    _, images, vocab = binary_vocab
    assert 6**2 < vocab.n_words <= 6**3
    assert vocab.children.shape == (vocab.n_nodes, 6)
    leaves = vocab.children[:, 0] < 0
    assert np.array_equal(np.sort(vocab.word_of_node[leaves]), np.arange(vocab.n_words))
    assert np.all(vocab.word_of_node[~leaves] == -1)
    assert np.all(vocab.idf >= 0) and np.all(np.isfinite(vocab.idf))
    assert vocab.info["training_images"] == len(images)
    assert "6" in repr(vocab) and "binary 256 bit" in repr(vocab)


def test_binary_centres_are_k_majority(binary_vocab):
    _, images, _ = binary_vocab
    x = np.concatenate(images)
    vocab = Vocabulary.train(images, binary=True, branching=6, depth=1, rng=np.random.default_rng(1), max_iter=500)
    # converged k-majority: each centre is the bit majority of the rows nearest to it
    kids = [c for c in vocab.children[0] if c >= 0]
    nearest = np.argmin(bow_distances.hamming(bow_distances.to_u64(x), bow_distances.to_u64(vocab.centres[kids])), axis=1)
    for i, c in enumerate(kids):
        bits = np.unpackbits(x[nearest == i], axis=1)
        np.testing.assert_array_equal(vocab.centres[c], np.packbits(2 * bits.sum(0) > len(bits)))


@pytest.mark.parametrize("binary", [True, False])
def test_vectorised_words_equal_a_naive_descent(binary, binary_vocab):
    rng = np.random.default_rng(3)
    if binary:
        _, _, vocab = binary_vocab
        _, queries = _binary_images(rng, n_images=1, n_desc=60)
    else:
        _, images = _float_images(rng)
        vocab = Vocabulary.train(images, binary=False, branching=5, depth=3, rng=np.random.default_rng(0))
        queries = [images[0][:60]]
    words = vocab.words(queries[0])
    assert words.dtype == np.int32
    assert [_naive_word(vocab, row) for row in queries[0]] == words.tolist()


def test_float_training_quantises_centres_consistently():
    rng = np.random.default_rng(4)
    _, images = _float_images(rng)
    vocab = Vocabulary.train(images, binary=False, branching=5, depth=2, rng=np.random.default_rng(0))
    assert vocab.centres.dtype == np.float32
    # 8-bit codes per component: at most 256 distinct values in each column
    assert max(len(np.unique(col)) for col in vocab.centres.T) <= 256
    again = Vocabulary.from_arrays(vocab.to_arrays())
    np.testing.assert_array_equal(again.centres, vocab.centres)
    np.testing.assert_array_equal(again.words(images[0]), vocab.words(images[0]))


def test_transform_is_l1_normalised_tf_idf(binary_vocab):
    _, images, vocab = binary_vocab
    v = vocab.transform(images[5])
    assert np.all(np.diff(v.word_ids) > 0)
    assert v.weights.sum() == pytest.approx(1.0)
    words = vocab.words(images[5])
    ids, counts = np.unique(words, return_counts=True)
    expected = counts * vocab.idf[ids]
    keep = expected > 0
    np.testing.assert_array_equal(v.word_ids, ids[keep])
    np.testing.assert_allclose(v.weights, expected[keep] / expected[keep].sum())
    empty = vocab.transform(np.zeros((0, 32), np.uint8))
    assert len(empty) == 0


def test_bad_inputs(binary_vocab):
    _, _, vocab = binary_vocab
    with pytest.raises(ValueError, match="width"):
        vocab.words(np.zeros((3, 16), np.uint8))
    with pytest.raises(ValueError, match="uint8"):
        vocab.words(np.zeros((3, 32), np.float32))
    with pytest.raises(ValueError, match="branching"):
        Vocabulary.train([np.zeros((3, 32), np.uint8)], binary=True, branching=1, rng=np.random.default_rng())
    with pytest.raises(ValueError, match="no training"):
        Vocabulary.train([], binary=True, rng=np.random.default_rng())


def test_identical_rows_make_a_leaf():
    rows = [np.zeros((50, 32), np.uint8), np.full((50, 32), 255, np.uint8)]
    vocab = Vocabulary.train(rows, binary=True, branching=4, depth=4, rng=np.random.default_rng(0))
    assert vocab.n_words == 2
    assert sorted(vocab.words(np.stack([rows[0][0], rows[1][0]])).tolist()) == [0, 1]


# ------------------------------------------------------------------------------------------
# scores and the database


def _dense(v: BowVector, n: int) -> np.ndarray:
    out = np.zeros(n)
    out[v.word_ids] = v.weights
    return out


def _random_bow(rng, n_words=50) -> BowVector:
    ids = np.sort(rng.choice(n_words, size=rng.integers(1, n_words), replace=False)).astype(np.int32)
    w = rng.random(len(ids)) + 1e-3
    return BowVector(ids, w / w.sum())


@settings(max_examples=50, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_l1_score_is_dbow2s(seed):
    rng = np.random.default_rng(seed)
    a, b = _random_bow(rng), _random_bow(rng)
    expected = 1.0 - 0.5 * np.abs(_dense(a, 50) - _dense(b, 50)).sum()
    assert l1_score(a, b) == pytest.approx(expected, abs=1e-12)
    assert l1_score(a, a) == pytest.approx(1.0)


@pytest.mark.parametrize("merge_postings", [7, 1000, 50_000])
def test_query_equals_brute_force_scoring(merge_postings):
    """Whether postings sit in the CSR table, the append buffer or both."""
    rng = np.random.default_rng(5)
    entries = [_random_bow(rng, 200) for _ in range(60)]
    db = BowDatabase(merge_postings=merge_postings)
    for i, v in enumerate(entries):
        db.add(("r", i), v)
    q = _random_bow(rng, 200)
    got = db.query(q, top_k=60)
    brute = sorted(((("r", i), l1_score(q, v)) for i, v in enumerate(entries)), key=lambda kv: -kv[1])
    brute = [kv for kv in brute if kv[1] > 0]
    assert [k for k, _ in got] == [k for k, _ in brute]
    np.testing.assert_allclose([s for _, s in got], [s for _, s in brute], rtol=1e-6)
    assert db.postings_read(q) == sum(len(np.intersect1d(q.word_ids, v.word_ids)) for v in entries)


def test_query_options():
    db = BowDatabase()
    db.add("a", BowVector(np.array([1, 2], np.int32), np.array([0.5, 0.5])))
    db.add("b", BowVector(np.array([2, 3], np.int32), np.array([0.5, 0.5])))
    db.add("c", BowVector(np.array([7], np.int32), np.array([1.0])))
    q = BowVector(np.array([1, 2], np.int32), np.array([0.5, 0.5]))
    assert db.query(q, 5) == [("a", 1.0), ("b", 0.5)]  # "c" shares no word: never touched
    assert db.query(q, 1) == [("a", 1.0)]
    assert db.query(q, 5, exclude=lambda key: key == "a") == [("b", 0.5)]
    assert db.query(q, 5, min_score=0.6) == [("a", 1.0)]
    assert db.query(q, 0) == []
    assert BowDatabase().query(q, 3) == []
    assert len(db) == 3 and "b" in db and "z" not in db
    with pytest.raises(ValueError, match="already"):
        db.add("a", q)


def test_database_recognises_noisy_views(binary_vocab):
    protos, _, vocab = binary_vocab
    rng = np.random.default_rng(6)
    places = [protos[rng.integers(0, len(protos), 200)] for _ in range(30)]
    db = BowDatabase()
    for i, place in enumerate(places):
        db.add(i, vocab.transform(_flip(place, 0.03, rng)))
    hits = [db.query(vocab.transform(_flip(place, 0.05, rng)), 1)[0][0] == i for i, place in enumerate(places)]
    assert all(hits)


# ------------------------------------------------------------------------------------------
# files


def test_save_load_roundtrip(tmp_path, binary_vocab):
    _, images, vocab = binary_vocab
    path = vocab.save(tmp_path / "v.npz")
    loaded = Vocabulary.load(path)
    np.testing.assert_array_equal(loaded.words(images[0]), vocab.words(images[0]))
    np.testing.assert_array_equal(loaded.idf, vocab.idf)
    assert loaded.info == vocab.info and loaded.binary and loaded.depth == 3
    with np.load(path, allow_pickle=False) as npz:  # plain arrays only
        assert set(npz.files) == {"header", "centres", "children", "word_of_node", "idf"}
    rng = np.random.default_rng(8)
    _, float_images = _float_images(rng)
    fv = Vocabulary.train(float_images, binary=False, branching=4, depth=2, rng=rng)
    loaded = Vocabulary.load(fv.save(tmp_path / "f.npz"))
    np.testing.assert_array_equal(loaded.centres, fv.centres)
    np.testing.assert_array_equal(loaded.idf, fv.idf)


def test_damaged_files_are_vocabulary_errors(tmp_path, binary_vocab):
    _, _, vocab = binary_vocab
    with pytest.raises(VocabularyError, match="does not exist"):
        Vocabulary.load(tmp_path / "missing.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(VocabularyError, match="cannot be read"):
        Vocabulary.load(tmp_path / "junk.npz")
    arrays = vocab.to_arrays()
    arrays["idf"] = arrays["idf"] + 1.0
    np.savez(tmp_path / "tampered.npz", **arrays)
    with pytest.raises(VocabularyError, match="checksum"):
        Vocabulary.load(tmp_path / "tampered.npz")
    arrays = vocab.to_arrays()
    arrays["header"] = np.array(str(arrays["header"]).replace('"format_version": 1', '"format_version": 99'))
    np.savez(tmp_path / "future.npz", **arrays)
    with pytest.raises(VocabularyError, match="format_version 99"):
        Vocabulary.load(tmp_path / "future.npz")


# ------------------------------------------------------------------------------------------
# shipped vocabularies and building them


def _registered() -> list[str]:
    import descriptors

    return list(descriptors.default_registry().names())


@pytest.mark.parametrize("name", _registered())
def test_every_descriptor_ships_a_vocabulary_that_fits_it(name):
    import descriptors

    path = loading.shipped_path(name)
    assert path.is_file(), f"no shipped vocabulary for {name}"
    assert path.stat().st_size < 2.5e6
    vocab = Vocabulary.load(path)
    info = descriptors.default_registry().info(name)
    assert vocab.binary == info.binary
    assert vocab.row_width == (info.bits // 8 if info.binary else info.bits // 32)
    assert vocab.info["descriptor"] == name
    limit = vocab.branching**vocab.depth
    assert 0.6 * limit < vocab.n_words <= limit


def test_missing_vocabulary_names_the_command(tmp_path, monkeypatch):
    monkeypatch.setattr(loading, "SHIPPED_DIR", tmp_path)
    with pytest.raises(VocabularyError, match="mrsim vocab build --descriptor hardnet64"):
        loading.load_vocabulary("hardnet64")


def test_vocabulary_of_another_descriptor_is_refused(tmp_path, monkeypatch):
    orb = Vocabulary.load(loading.shipped_path("orb256"))
    monkeypatch.setattr(loading, "SHIPPED_DIR", tmp_path)
    orb.save(tmp_path / "brief256.npz")
    with pytest.raises(VocabularyError, match="trained for descriptor 'orb256'"):
        loading.load_vocabulary("brief256")


def test_cli_build_goes_to_the_cache_and_is_deterministic(tmp_path, monkeypatch, capsys):
    from mrsim.cli import main

    monkeypatch.setattr(loading, "SHIPPED_DIR", tmp_path / "none")
    args = ["vocab", "build", "--descriptor", "brief256", "--views-per-image", "1", "--depth", "2"]
    assert main(args) == 0
    assert "wrote" in capsys.readouterr().out
    cached = loading.cache_path("brief256")
    assert cached.is_file()
    vocab = loading.load_vocabulary("brief256")  # found in the cache
    assert vocab.info["settings"]["depth"] == 2 and vocab.n_words <= 100
    first = cached.read_bytes()
    assert main(args + ["--out", str(tmp_path / "again.npz")]) == 0
    assert (tmp_path / "again.npz").read_bytes() == first


def test_cli_unknown_descriptor_is_one_line(capsys):
    from mrsim.cli import main

    assert main(["vocab", "build", "--descriptor", "brief265"]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "brief256" in err


def test_build_settings_are_validated():
    with pytest.raises(VocabularyError, match="depth"):
        vocab_build.VocabBuildSettings("brief256", depth=9)
    with pytest.raises(VocabularyError, match="branching"):
        vocab_build.VocabBuildSettings("brief256", branching=1)


def test_training_views_are_deterministic_and_varied():
    settings = vocab_build.VocabBuildSettings("brief256", views_per_image=2)
    a = list(vocab_build.training_images(settings))
    b = list(vocab_build.training_images(settings))
    assert len(a) == 2 * len(vocab_build.SKIMAGE_IMAGES)
    assert all(x.shape == (480, 752) and x.dtype == np.uint8 for x in a)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not np.array_equal(a[0], a[1])  # two different views of the same photograph


# ------------------------------------------------------------------------------------------
# real images


@pytest.mark.parametrize("name, graf_views", [("brief256", 2), ("sift128", 6)])
def test_recognises_real_scenes_across_viewpoints(shared_data, name, graf_views):
    """HPatches 'v_churchill' views 2-6 and Oxford 'graffiti' views 2..``graf_views`` retrieve
    their own reference view from a database that also holds EuRoC frames; the vocabulary never
    saw any of them. (Upright BRIEF loses graffiti beyond its 20 degree view, as expected.)"""
    import cv2

    import descriptors

    def grey(path):
        img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        scale = 752 / max(img.shape)
        return cv2.resize(img, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA) if scale < 1 else img

    vocab = loading.load_vocabulary(name)
    extractor = descriptors.default_registry().make(name)

    def bow(img):
        return vocab.transform(extractor.compute(img, descriptors.detect_corners(img, 650))[1])

    church = [shared_data / "hpatches" / "v_churchill" / f"{i}.ppm" for i in range(1, 7)]
    graf = [shared_data / "oxford_graf" / f"img{i}.png" for i in range(1, graf_views + 1)]
    euroc = sorted((shared_data / "euroc_v101_micro" / "mav0" / "cam0" / "data").glob("*.png"))[::20]
    db = BowDatabase()
    db.add("church", bow(grey(church[0])))
    db.add("graf", bow(grey(graf[0])))
    for i, path in enumerate(euroc):
        db.add(f"euroc{i}", bow(grey(path)))
    for key, views in (("church", church[1:]), ("graf", graf[1:])):
        for path in views:
            assert db.query(bow(grey(path)), 1)[0][0] == key, path.name


def test_ties_and_long_exclusions_keep_the_order():
    """Many equal scores and an exclude that drops most entries: still best first, ties by
    insertion order, nothing lost past the sorted head."""
    rng = np.random.default_rng(7)
    db = BowDatabase(merge_postings=64)
    scores = {}
    for i in range(300):
        w = float(rng.choice([0.2, 0.5, 0.7]))
        db.add(i, BowVector(np.array([0, 1 + i], np.int32), np.array([w, 1.0 - w])))
        scores[i] = w
    q = BowVector(np.array([0], np.int32), np.array([1.0]))
    expected = sorted(scores, key=lambda i: (-scores[i], i))
    assert [k for k, _ in db.query(q, 300)] == expected
    keep_odd = [k for k, _ in db.query(q, 50, exclude=lambda k: k % 7 != 0)]
    assert keep_odd == [i for i in expected if i % 7 == 0][:50]


# ------------------------------------------------------------------------------------------
# the BoW memo (mrsim.server.bow_memo)


class _Store:
    def __init__(self, name):
        self.name = name

    def identity(self):
        return {"seq": self.name}


def test_memo_returns_what_transform_returns_and_persists(tmp_path, binary_vocab):
    from mrsim.cache import ArrayCache
    from mrsim.server.bow_memo import BowMemo

    images, binary_vocab = binary_vocab[1][:6], binary_vocab[2]
    cache = ArrayCache("bow", root=tmp_path)
    memo = BowMemo.for_stores(binary_vocab, [_Store("a"), _Store("b")], cache)
    assert memo.binary == binary_vocab.binary and memo.n_words == binary_vocab.n_words
    first = [memo.transform(d) for d in images]
    assert memo.hits == 0 and len(memo) == len(images)
    assert memo.transform(images[2]) is first[2] and memo.hits == 1
    assert memo.save() and not memo.save()  # nothing new the second time
    warm = BowMemo.for_stores(binary_vocab, [_Store("b"), _Store("a")], cache)  # same stores
    for d in images:
        got, want = warm.transform(d), binary_vocab.transform(d)
        assert got.word_ids.dtype == want.word_ids.dtype and got.weights.dtype == want.weights.dtype
        assert np.array_equal(got.word_ids, want.word_ids)
        assert np.array_equal(got.weights, want.weights)  # bit for bit
    assert warm.hits == len(images) and not warm.save()
    other = BowMemo.for_stores(binary_vocab, [_Store("c")], cache)
    assert len(other) == 0  # other stores: another entry
    changed = images[0].copy()
    changed[0, 0] ^= 1  # one bit: another digest, computed afresh
    assert np.array_equal(warm.transform(changed).word_ids, binary_vocab.transform(changed).word_ids)
    assert warm.hits == len(images)


def test_memo_reads_a_corrupt_entry_as_missing(tmp_path, binary_vocab):
    from mrsim.cache import ArrayCache
    from mrsim.server.bow_memo import BowMemo

    images, binary_vocab = binary_vocab[1][:3], binary_vocab[2]
    cache = ArrayCache("bow", root=tmp_path)
    memo = BowMemo.for_stores(binary_vocab, [_Store("a")], cache)
    for d in images:
        memo.transform(d)
    memo.save()
    (path,) = list(tmp_path.rglob("*.arr"))
    blob = bytearray(path.read_bytes())
    blob[-40] ^= 0xFF
    path.write_bytes(bytes(blob))
    again = BowMemo.for_stores(binary_vocab, [_Store("a")], cache)
    assert len(again) == 0  # read as missing
    assert np.array_equal(again.transform(images[1]).weights, binary_vocab.transform(images[1]).weights)
    assert again.save()  # rewritten whole
