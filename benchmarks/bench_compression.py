"""Where exchange.compression's bytes go: per array of a keyframe message, bits per feature raw,
with the version-2 packing (byte shuffle + Zstandard level 10 per array, what the codec sent
before message version 3) and with the current packing (integer keypoints, 3D points as z plus
the residual against a pinhole prediction, Zstandard level 15), and the measured entropy of the
descriptor bits.

    python benchmarks/bench_compression.py [--descriptor brief256 student64] [--keyframes 30]
                                           [--sequence MH_01] [--appearance euroc]

Takes keyframes at 7 Hz from the start of a synthetic sequence (features from the cache, or
extracted), encodes each with none / lossless / quantised and prints the mean bytes per keyframe
and bits per feature of whole messages, then each array's bits per feature (array sizes exclude
the header and CRC; the points' bits are spread over all features, window and extra). Each
array compressed alone: the whole message, one Zstandard frame, is a little smaller than the sum.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

ARRAYS = ("keypoints", "points3d", "descriptors")


def bit_entropy(desc: np.ndarray) -> float:
    """Sum over descriptor bits of the entropy of each bit's marginal (bits per descriptor): an
    upper bound of what a coder of independent bits could reach."""
    bits = np.unpackbits(desc, axis=1).astype(np.float64)
    p = bits.mean(0)
    with np.errstate(divide="ignore", invalid="ignore"):
        h = -(p * np.log2(p) + (1 - p) * np.log2(1 - p))
    return float(np.nan_to_num(h).sum())


def _v2_array(arr: np.ndarray) -> int:
    from mrsim.compression import shuffle, zstd_compress

    a = arr if arr.dtype == np.uint8 else arr.astype("<f4")
    return len(zstd_compress(shuffle(a), 10))


def measure(descriptor: str, sequence: str, appearance: str, n_kf: int) -> dict:
    from mrsim.compression import KEYFRAME_ZSTD_LEVEL, planes, shuffle, zstd_compress
    from mrsim.config.scenario import FeatureSpec
    from mrsim.data.sources import open_source
    from mrsim.messages import KeyframeMessage, descriptor_code, decode
    from mrsim.robot.features import FeatureStore, noisy_points3d
    from mrsim.robot.keyframes import rate_keyframes

    seq = open_source(f"synthetic:{sequence}", appearance=appearance)
    frames = seq.frames_with_ground_truth()
    t = seq.frame_t_ns[frames] * 1e-9
    kfs = frames[np.flatnonzero(rate_keyframes(t, 7.0))[:n_kf]]
    spec = FeatureSpec()
    store = FeatureStore(seq, descriptor, spec)
    rng = np.random.default_rng(0)
    tot: dict[str, float] = {}
    feats = 0
    t_enc = {"lossless": 0.0, "quantised": 0.0}
    binaries = []

    def add(key, v):
        tot[key] = tot.get(key, 0) + v

    for idx in kfs:
        f = store.get(int(idx))
        pts = noisy_points3d(f, store.camera.K, spec, rng)
        binary = f.descriptors.dtype == np.uint8
        bits = f.descriptors.shape[1] * (8 if binary else 32)
        msg = KeyframeMessage(0, 0, 0, np.eye(4), f.keypoints_xy, pts, f.descriptors,
                              descriptor_code(descriptor), bits)
        feats += f.n_features
        add("none", len(msg.encode()))
        for m in ("lossless", "quantised"):
            t0 = time.perf_counter()
            data = msg.encode(m)
            t_enc[m] += time.perf_counter() - t0
            add(m, len(data))
        out = decode(msg.encode("lossless"), {msg.descriptor_code: binary})
        assert np.array_equal(out.points3d_cam, pts.astype(np.float32))  # lossless indeed
        if binary:
            binaries.append(f.descriptors)
        for name, arr in zip(ARRAYS, (f.keypoints_xy, pts, f.descriptors)):
            add(f"{name}/raw", np.ascontiguousarray(arr if binary or name != "descriptors"
                                                    else arr.astype("<f4")).nbytes)
            add(f"{name}/v2", _v2_array(arr))
        for m in ("lossless", "quantised"):
            for name, ps in planes(f.keypoints_xy, pts, f.descriptors, m)[2].items():
                add(f"{name}/{m}", len(zstd_compress(b"".join(shuffle(p) for p in ps),
                                                     KEYFRAME_ZSTD_LEVEL)))
    n = len(kfs)
    ent = bit_entropy(np.concatenate(binaries)) if binaries else None
    return {"n": n, "features": feats / n, "tot": {k: v / n for k, v in tot.items()},
            "ms": {k: 1e3 * v / n for k, v in t_enc.items()}, "entropy_bits": ent}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--descriptor", nargs="+", default=["brief256", "student64"])
    ap.add_argument("--keyframes", type=int, default=30)
    ap.add_argument("--sequence", default="MH_01")
    ap.add_argument("--appearance", default="euroc")
    args = ap.parse_args(argv)
    for d in args.descriptor:
        r = measure(d, args.sequence, args.appearance, args.keyframes)
        t, nf = r["tot"], r["features"]
        print(f"{d}: {r['n']} keyframes of synthetic {args.sequence} ({args.appearance}), "
              f"{nf:.0f} features each")
        for m in ("none", "lossless", "quantised"):
            cut = 100 * (1 - t[m] / t["none"])
            enc = f"  encode {r['ms'][m]:.2f} ms" if m in r["ms"] else ""
            print(f"  {m:9s} {t[m]:9,.0f} B/keyframe  {8 * t[m] / nf:6.1f} bit/feature"
                  f"  {cut:5.1f} % fewer{enc}")
        print(f"    bits per feature   {'raw':>7s} {'v2 lossless':>12s} {'lossless':>9s} "
              f"{'quantised':>10s}")
        for a in ARRAYS:
            row = [8 * t[f"{a}/{k}"] / nf for k in ("raw", "v2", "lossless", "quantised")]
            print(f"    {a:16s} {row[0]:7.1f} {row[1]:12.1f} {row[2]:9.1f} {row[3]:10.1f}")
        if r["entropy_bits"] is not None:
            bits = 8 * t["descriptors/raw"] / nf
            print(f"    descriptor bits: marginal entropy {r['entropy_bits']:.1f} of {bits:.0f} "
                  f"bits ({100 * (1 - r['entropy_bits'] / bits):.1f} % below raw)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
