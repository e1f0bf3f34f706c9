"""Descriptor speed figures for the simulator (prints; not a test).

Per registered descriptor: parameters, ms to describe 500 patches/keypoints, and ms for one
simulator keyframe (detect ~650 corners on a 752x480 frame - scikit-image's astronaut - then describe them), all on ONE CPU
thread. Also the student/HardNet-64 ratios the issue asks about.

    python benchmarks/bench_descriptors.py [--repeats N] [--batch-patches N]

``--batch-patches`` overrides how many patches a CNN describes per forward pass (default
``descriptors.cnn.BATCH_PATCHES``); compare 64 with 1024 to see the cache effect.
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def keyframe_ms(descriptor, image: np.ndarray, n: int, repeats: int) -> tuple[float, float, int]:
    from descriptors import detect_corners

    best_detect = best_describe = float("inf")
    kept = 0
    for _ in range(repeats + 1):
        t0 = time.perf_counter()
        kp = detect_corners(image, n)
        t1 = time.perf_counter()
        k, _ = descriptor.compute(image, kp)
        t2 = time.perf_counter()
        best_detect, best_describe = min(best_detect, t1 - t0), min(best_describe, t2 - t1)
        kept = len(k)
    return 1e3 * best_detect, 1e3 * best_describe, kept


def main() -> None:
    import cv2
    import torch

    import descriptors.cnn
    from descriptors import default_registry
    from descriptors.bench import time_descriptor
    from descriptors.errors import DescriptorError
    from descriptors.patchdata import sample_image

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--corners", type=int, default=650)
    parser.add_argument("--batch-patches", type=int, default=None)
    args = parser.parse_args()
    if args.batch_patches is not None:
        descriptors.cnn.BATCH_PATCHES = max(1, args.batch_patches)
    torch.set_num_threads(1)
    cv2.setNumThreads(1)
    image = cv2.resize(sample_image("astronaut"), (752, 480), interpolation=cv2.INTER_AREA)
    registry = default_registry()
    print(f"one CPU thread (torch {torch.get_num_threads()}, OpenCV {cv2.getNumThreads()}); "
          f"frame 752x480, {args.corners} corners requested; "
          f"{descriptors.cnn.BATCH_PATCHES} patches per forward pass")
    print(f"{'descriptor':<22}{'bits':>6}{'params':>11}{'ms/500':>9}{'detect ms':>11}{'describe ms':>13}{'kept':>6}")
    ms500 = {}
    params = {}
    for name in registry.names():
        try:
            d = registry.make(name)
        except DescriptorError as exc:
            print(f"{name:<22} skipped: {exc}")
            continue
        params[name] = int(getattr(d, "params", 0))
        ms500[name] = time_descriptor(d, repeats=args.repeats)
        det, desc, kept = keyframe_ms(d, image, args.corners, args.repeats)
        print(f"{name:<22}{d.bits:>6}{params[name]:>11,}{ms500[name]:>9.1f}{det:>11.1f}{desc:>13.1f}{kept:>6}")
    if "student64" in ms500 and "hardnet64" in ms500:
        print(f"student64 / hardnet64: params x{params['student64'] / params['hardnet64']:.3f}, "
              f"speed-up x{ms500['hardnet64'] / ms500['student64']:.1f} (500 patches)")


if __name__ == "__main__":
    main()
