"""Where exchange.compression's bytes go: per array of a keyframe message, how much Zstandard
(after the byte shuffle) and the fixed-point quantisation save, per descriptor.

    python benchmarks/bench_compression.py [--descriptor brief256 student64] [--keyframes 30]
                                           [--sequence MH_01] [--appearance euroc]

Takes keyframes at 7 Hz from the start of a synthetic sequence (features from the cache, or
extracted), encodes each with none / lossless / quantised and prints the mean bytes per keyframe
and per feature, and each array's share and compressed size (array sizes exclude the 80-byte
header and CRC).
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def measure(descriptor: str, sequence: str, appearance: str, n_kf: int) -> dict:
    from mrsim.compression import _planes, shuffle, zstd_compress
    from mrsim.config.scenario import FeatureSpec
    from mrsim.data.sources import open_source
    from mrsim.messages import KeyframeMessage, descriptor_code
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
    for idx in kfs:
        f = store.get(int(idx))
        pts = noisy_points3d(f, store.camera.K, spec, rng)
        bits = f.descriptors.shape[1] * (8 if f.descriptors.dtype == np.uint8 else 32)
        msg = KeyframeMessage(0, 0, 0, np.eye(4), f.keypoints_xy, pts, f.descriptors,
                              descriptor_code(descriptor), bits)
        feats += f.n_features
        tot["none"] = tot.get("none", 0) + len(msg.encode())
        for m in ("lossless", "quantised"):
            t0 = time.perf_counter()
            tot[m] = tot.get(m, 0) + len(msg.encode(m))
            t_enc[m] += time.perf_counter() - t0
        for q, tag in ((False, "lossless"), (True, "quantised")):
            for name, arr in zip(("keypoints", "points3d", "descriptors"),
                                 _planes(f.keypoints_xy, pts, f.descriptors, q)):
                raw = np.ascontiguousarray(arr).nbytes
                tot[f"{name}/raw/{tag}"] = tot.get(f"{name}/raw/{tag}", 0) + raw
                tot[f"{name}/zstd/{tag}"] = tot.get(f"{name}/zstd/{tag}", 0) + len(
                    zstd_compress(shuffle(arr)))
    n = len(kfs)
    return {"n": n, "features": feats / n, "tot": {k: v / n for k, v in tot.items()},
            "ms": {k: 1e3 * v / n for k, v in t_enc.items()}, "feats_total": feats}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--descriptor", nargs="+", default=["brief256", "student64"])
    ap.add_argument("--keyframes", type=int, default=30)
    ap.add_argument("--sequence", default="MH_01")
    ap.add_argument("--appearance", default="euroc")
    args = ap.parse_args(argv)
    for d in args.descriptor:
        r = measure(d, args.sequence, args.appearance, args.keyframes)
        t = r["tot"]
        print(f"{d}: {r['n']} keyframes of synthetic {args.sequence} ({args.appearance}), "
              f"{r['features']:.0f} features each")
        for m in ("none", "lossless", "quantised"):
            cut = 100 * (1 - t[m] / t["none"])
            enc = f"  encode {r['ms'][m]:.2f} ms" if m in r["ms"] else ""
            print(f"  {m:9s} {t[m]:9,.0f} B/keyframe  {8 * t[m] / r['features']:6.1f} bit/feature"
                  f"  {cut:5.1f} % fewer{enc}")
        arrays = sum(t[f"{a}/raw/lossless"] for a in ("keypoints", "points3d", "descriptors"))
        for a in ("keypoints", "points3d", "descriptors"):
            raw, z = t[f"{a}/raw/lossless"], t[f"{a}/zstd/lossless"]
            qraw, qz = t[f"{a}/raw/quantised"], t[f"{a}/zstd/quantised"]
            print(f"    {a:11s} {100 * raw / arrays:4.1f} % of the arrays: {raw:7,.0f} B -> "
                  f"lossless {z:7,.0f} B ({100 * (1 - z / raw):5.1f} % fewer); quantised "
                  f"{qraw:7,.0f} -> {qz:7,.0f} B")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
