"""Speed of the synthetic machine hall: rendering, frame cache, ORB keypoints, flight statistics.

    python benchmarks/bench_render.py [--sequence MH_01] [--appearance euroc] [--frames 300]
                                      [--threads N] [--all-frames]
    python benchmarks/bench_render.py --check [--record FILE | --against FILE] [--every N]

Renders cam0 + depth (the simulator's keyframe path: rasterise, photometric effects, depth in
metres; for ``euroc``/``hard`` also light, auto-exposure, motion blur, lens and sensor) at frames
spread along the flight and prints frames per second, wall and CPU, and the CPU milliseconds of
each stage. The target is >= 40 frames/s on one core. ``--all-frames`` renders every frame of the
sequence from both cameras (what writing a full ASL folder does) and reports peak memory.
The frame cache is bypassed for the render figures and measured on its own.

``--check`` renders a fixed set of frames (20 spread over each of MH_01, MH_03 and MH_05; with
``--every N`` every N-th frame of all five sequences) in every appearance and prints one digest
per appearance and sequence (cam0 image, cam0 depth and cam1 image of every frame, bit for bit);
``--record FILE`` writes the per-frame digests, ``--against FILE`` compares with such a file,
lists the frames that differ and exits 1 if any does: a renderer change that is meant to be
exact shows it with one command.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import resource
import tempfile
import time

import numpy as np


def _timed(fn, items):
    w0, c0 = time.perf_counter(), time.process_time()
    for x in items:
        fn(x)
    n = max(len(items), 1)
    return (time.perf_counter() - w0) / n, (time.process_time() - c0) / n


# (object path from the sequence's cam0 renderer, method, label) of the stages timed per frame
_HALL_STAGES = (
    ("renderer", "render", "rasterise (canvas albedo, inverse depth, face ids)"),
    ("renderer", "_visible_faces", "  of which culling, clipping, ordering"),
    ("renderer", "_face_maps", "  of which per-face maps and texture levels"),
    ("", "_light", "light at the coarse samples"),
    ("", "_expose", "auto-exposure"),
    ("", "_blur_vectors", "motion-blur vectors"),
    ("", "_sample", "blur samples through the lens"),
    ("", "_sensor", "sensor noise"),
    ("", "_standard_depth", "depth in the undistorted camera"),
)
_EASY_STAGES = (
    ("", "render", "rasterise (albedo, inverse depth)"),
    ("", "_visible_faces", "  of which culling, clipping, ordering"),
    ("", "_face_maps", "  of which per-face maps and texture levels"),
)


def _time_stages(root, stages) -> dict:
    """Wrap the listed methods of ``root`` (or of ``root.<path>``) so that each call adds its
    CPU seconds to the returned ``{label: seconds}``."""
    spent = {}

    def wrap(obj, name, label):
        fn = getattr(obj, name)

        def timed(*args, **kwargs):
            c0 = time.process_time()
            try:
                return fn(*args, **kwargs)
            finally:
                spent[label] = spent.get(label, 0.0) + time.process_time() - c0

        setattr(obj, name, timed)

    for path, name, label in stages:
        wrap(getattr(root, path) if path else root, name, label)
    return spent


def _print_stages(stages, spent: dict, total_cpu_s: float, n_frames: int) -> None:
    top = 0.0
    for _, _, label in stages:
        seconds = spent.get(label, 0.0)
        if not label.startswith(" "):
            top += seconds
        print(f"    {label:<50s} {seconds / n_frames * 1e3:6.2f} ms")
    print(f"    {'everything else (gain, resize, memo, poses)':<50s} "
          f"{(total_cpu_s - top) / n_frames * 1e3:6.2f} ms")


def _check(a) -> int:
    """The ``--check`` mode: digests of a fixed set of frames in every appearance."""
    import json

    from mrsim.atomic import atomic_write_text
    from mrsim.data.synth import KNOWN_SEQUENCES, make_sequence
    from mrsim.data.synth.frame_digest import (
        CHECK_APPEARANCES, CHECK_SEQUENCES, frame_digest, spread_frames,
    )

    if a.every < 0:
        raise SystemExit(f"bench_render: --every must be a positive frame step, got {a.every}")
    wanted = None
    if a.against:
        try:
            with open(a.against) as f:
                wanted = json.load(f)
        except (OSError, ValueError) as e:
            raise SystemExit(f"bench_render: --against {a.against}: cannot read digests "
                             f"written by --record ({e.__class__.__name__}: {e})") from None
        if not isinstance(wanted, dict):
            raise SystemExit(f"bench_render: --against {a.against}: not a digest file written "
                             "by --record")
    sequences = KNOWN_SEQUENCES if a.every else CHECK_SEQUENCES
    recorded, n_differ, n_frames = {}, 0, 0
    for appearance in CHECK_APPEARANCES:
        for name in sequences:
            seq = make_sequence(name, seed=0, appearance=appearance)
            n = len(seq.frame_t_ns)
            c0 = time.process_time()
            frames = range(0, n, a.every) if a.every else spread_frames(n, 20)
            got = {str(i): frame_digest(seq, i) for i in frames}
            recorded[f"{appearance}/{name}"] = got
            total = hashlib.blake2b("".join(got.values()).encode(), digest_size=8).hexdigest()
            line = (f"{appearance:>5s} {name}: {len(got):5d} frames, digest {total} "
                    f"({(time.process_time() - c0) / len(got) * 1e3:.0f} ms CPU per frame)")
            if wanted is not None:
                ref = wanted.get(f"{appearance}/{name}", {})
                common = sorted(set(got) & set(ref), key=int)
                differ = [i for i in common if got[i] != ref[i]]
                n_differ += len(differ)
                n_frames += len(common)
                line += (f"; {len(common)} compared, {len(differ)} differ"
                         + (f": frames {', '.join(differ[:12])}" if differ else ""))
            print(line, flush=True)
    if a.record:
        atomic_write_text(a.record, json.dumps(recorded, indent=0))
        print(f"per-frame digests written to {a.record}")
    if wanted is not None:
        verdict = "IDENTICAL" if n_differ == 0 and n_frames else "DIFFERENT"
        print(f"{verdict}: {n_differ} of {n_frames} frames differ from {a.against}")
        return 0 if verdict == "IDENTICAL" else 1
    return 0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sequence", default="MH_01")
    ap.add_argument("--appearance", default="euroc", help="easy, euroc (default) or hard")
    ap.add_argument("--frames", type=int, default=300, help="frames to render per measurement")
    ap.add_argument("--threads", type=int, default=None, help="cv2.setNumThreads (default: cv2's)")
    ap.add_argument("--all-frames", action="store_true", help="render every frame, both cameras")
    ap.add_argument("--check", action="store_true",
                    help="digests of fixed frames in every appearance (no timing)")
    ap.add_argument("--every", type=int, default=0,
                    help="--check: every N-th frame of all five sequences instead")
    ap.add_argument("--record", help="--check: write the per-frame digests to this JSON file")
    ap.add_argument("--against", help="--check: compare with digests written by --record")
    a = ap.parse_args()
    os.environ["MRSIM_FRAME_CACHE_MB"] = "0"

    import cv2

    if a.threads is not None:
        cv2.setNumThreads(a.threads)
    if a.check:
        raise SystemExit(_check(a))
    os.environ["MRSIM_CACHE"] = tempfile.mkdtemp(prefix="mrsim-bench-render-")
    from mrsim.data.synth import KNOWN_SEQUENCES, get_appearance, make_sequence
    from mrsim.data.synth.cache import FrameCache
    from mrsim.data.synth.trajectories import PLANS, SmoothFlight
    from mrsim.data.synth.world import build_world

    print(
        f"cores {os.cpu_count()}, cv2 threads {cv2.getNumThreads()}, load {os.getloadavg()[0]:.1f}"
    )
    recipe = get_appearance(a.appearance, "--appearance").textures
    t0 = time.perf_counter()
    world = build_world(recipe=recipe)
    t_cold = time.perf_counter() - t0
    build_world.cache_clear()
    t0 = time.perf_counter()
    world = build_world(recipe=recipe)
    t_warm = time.perf_counter() - t0
    print(
        f"world: {len(world.faces)} faces, {len(world.boxes)} boxes, textures "
        f"{world.texture_bytes / 2**20:.1f} MiB; built in {t_cold:.2f} s cold, "
        f"{t_warm:.2f} s from the cache"
    )

    t0 = time.perf_counter()
    seq = make_sequence(a.sequence, seed=0, appearance=a.appearance)
    print(
        f"make_sequence({a.sequence!r}): {time.perf_counter() - t0:.2f} s, "
        f"{len(seq.frame_t_ns)} frames, {len(seq.imu)} IMU samples"
    )
    n = len(seq.frame_t_ns)
    frames = np.linspace(0, n - 1, min(a.frames, n)).astype(int).tolist()
    seq.image(frames[0])
    renderer = seq._renderer(0)
    renderer = getattr(renderer, "renderer", renderer)  # the hall camera's canvas rasteriser
    poses = [seq.T_world_cam(i) for i in frames]
    wall, cpu = _timed(renderer.render, poses)
    print(
        f"rasterise cam0 + inverse depth : {1 / wall:6.1f} frames/s wall, "
        f"{cpu * 1e3:5.1f} ms CPU per frame"
    )

    def keyframe(i):  # what the simulator asks for at a keyframe
        seq._memo.clear()
        seq.image(i)
        seq.depth(i)

    wall, cpu = _timed(keyframe, frames)
    print(
        f"cam0 image + depth (metres)    : {1 / wall:6.1f} frames/s wall, "
        f"{cpu * 1e3:5.1f} ms CPU per frame = {1 / cpu:5.1f} frames/s per core "
        "(target >= 40)"
    )
    stages = _EASY_STAGES if seq.appearance.legacy else _HALL_STAGES
    spent = _time_stages(seq._renderer(0), stages)
    c0 = time.process_time()
    for i in frames:
        keyframe(i)
    print(f"  CPU per stage (a second pass over the same {len(frames)} frames):")
    _print_stages(stages, spent, time.process_time() - c0, len(frames))
    wall, cpu = _timed(lambda i: seq.image(i, 1), frames)
    print(
        f"cam1 image (when asked)        : {1 / wall:6.1f} frames/s wall, "
        f"{cpu * 1e3:5.1f} ms CPU per frame"
    )

    cache = FrameCache(budget_bytes=2**40)
    images = [seq.image(i) for i in frames[:60]]
    keys = [{"bench": k} for k in range(len(images))]
    wall_put, cpu_put = _timed(lambda k: cache.put(keys[k], images[k]), range(len(images)))
    wall_get, cpu_get = _timed(lambda k: cache.get(keys[k], images[k].shape), range(len(images)))
    size = np.mean([cache.path(k).stat().st_size for k in keys])
    print(
        f"frame cache (grey PNG)         : put {wall_put * 1e3:.1f} ms ({cpu_put * 1e3:.1f} CPU), "
        f"get {wall_get * 1e3:.1f} ms ({cpu_get * 1e3:.1f} CPU), {size / 1024:.0f} kB per frame"
    )

    orb = cv2.ORB_create(nfeatures=1000)
    counts = np.array([len(orb.detect(seq.image(i), None)) for i in frames])
    print(
        f"ORB (nfeatures=1000) keypoints : >= 500 on {100 * np.mean(counts >= 500):.1f}% of "
        f"{len(counts)} frames, min {counts.min()}, median {np.median(counts):.0f}"
    )

    print(
        "flights (stand-in vs real)      duration s    path m         height m              "
        "speed mean / p90 m/s"
    )
    for name in KNOWN_SEQUENCES:
        plan = PLANS[name]
        f = SmoothFlight(plan, 0)
        t = np.arange(0, f.duration_s, 0.005)
        p = f.position(t)
        v = np.linalg.norm(f.velocity(t), axis=1)
        length = np.linalg.norm(np.diff(p, axis=0), axis=1).sum()
        lo, hi = plan.height_range_m
        print(
            f"  {name}: {f.duration_s:6.1f} / {plan.duration_s:6.1f}  {length:6.1f} / "
            f"{plan.path_length_m:6.1f}  {p[:, 2].min():5.2f}..{p[:, 2].max():4.2f} / "
            f"{lo:5.2f}..{hi:4.2f}  {v.mean():4.2f} / {np.percentile(v, 90):4.2f}"
        )

    if a.all_frames:
        full = make_sequence(a.sequence, seed=0, appearance=a.appearance)
        w0 = time.perf_counter()
        for i in range(len(full.frame_t_ns)):
            full.image(i, 0)
            full.image(i, 1)
            full.depth(i)
        wall = time.perf_counter() - w0
        print(f"all {len(full.frame_t_ns)} frames, both cameras + depth: {wall:.1f} s")
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak RSS {peak_mb:.0f} MB")


if __name__ == "__main__":
    main()
