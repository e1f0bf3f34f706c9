"""``mrsim descriptors list|check|train|eval|bench``: the descriptor package's command line."""

from __future__ import annotations

import argparse
import os
from pathlib import Path


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser("descriptors", help="list, train, evaluate and time feature descriptors")
    sub = parser.add_subparsers(dest="descriptors_command", metavar="ACTION")
    parser.set_defaults(func=lambda ns: (parser.print_help(), 0)[1])

    p = sub.add_parser("list", help="every registered descriptor with its size in bits and origin")
    p.set_defaults(func=_list)

    p = sub.add_parser(
        "check", help="run the descriptor contract (wire size, shape, determinism, empty input)",
        description="Run the contract every built-in descriptor passes on NAME: it builds with "
        "its registered wire size, returns the right shape and dtype, is deterministic and "
        "handles empty input. Exit status 1 when a check fails.")
    p.add_argument("name", metavar="NAME", help="a registered name, a plugin's, or torchscript:PATH")
    p.set_defaults(func=_check)

    p = sub.add_parser("train", help="train a CNN descriptor from a YAML config")
    p.add_argument("--config", required=True, type=Path, help="descriptors/configs/<name>.yaml")
    p.add_argument("--quick", action="store_true", help="a tiny run (seconds) for tests and smoke checks")
    p.add_argument("--work-dir", type=Path, help="data cache and checkpoints (default: cache dir)")
    p.add_argument("--weights-dir", type=Path,
                   help="where <name>.pt and <name>.md go (default: the package's weights; with --quick: WORK_DIR/weights)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--snapshot", action="store_true",
                   help="do not train: write the weights of the last checkpoint in WORK_DIR (a run in progress)")
    p.set_defaults(func=_train)

    p = sub.add_parser("eval", help="FPR95, mAP and matching accuracy on HPatches/Oxford sequences")
    p.add_argument("--hpatches", required=True, type=Path, action="append",
                   help="a sequence folder or a folder of sequences (repeatable)")
    p.add_argument("--descriptor", action="append",
                   help="descriptor name (repeatable; default: all); tfeat:PATH evaluates TFeat weights")
    p.add_argument("--corners", type=int, default=1000, help="corners detected per reference image")
    p.add_argument("--protocol", choices=("aligned", "keypoints"), default="aligned",
                   help="aligned: HPatches patch verification (view resampled onto the reference "
                        "geometry); keypoints: described at the projected corners, as in the simulator")
    p.add_argument("--csv", type=Path, help="write descriptor,bits,fpr95,map,match_acc")
    p.set_defaults(func=_eval)

    p = sub.add_parser("bench", help="parameters and CPU time to describe 500 patches")
    p.add_argument("--descriptor", action="append", help="descriptor name (repeatable; default: all)")
    p.add_argument("--csv", type=Path, help="write descriptor,params,ms_per_500")
    p.set_defaults(func=_bench)


def _registry():
    from descriptors import default_registry

    return default_registry()


def _names(registry, requested: list[str] | None) -> list[str]:
    if not requested:
        return registry.names()
    for name in requested:
        registry.info(name)  # unknown -> DescriptorError with did-you-mean
    return list(requested)


def _write_csv(path: Path, rows: list[dict], columns: tuple[str, ...]) -> None:
    import csv

    from mrsim.atomic import atomic_write

    def write(f) -> None:
        writer = csv.DictWriter(f, fieldnames=columns, extrasaction="ignore",
                                lineterminator="\r\n")  # what csv writes by default
        writer.writeheader()
        for row in rows:
            writer.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in row.items()})

    atomic_write(path, write, text=True)


def _list(ns: argparse.Namespace) -> int:
    registry = _registry()
    for name in registry.names():
        info = registry.info(name)
        kind = "binary" if info.binary else "float32"
        print(f"{name:<22} {info.bits:>5} bits  {kind:<8} {info.origin:<28} {info.summary}")
    for name, problem in sorted(registry.problems().items()):
        print(f"{name:<22} unusable: {problem}")
    print("(torchscript:PATH[?binary=true] uses a TorchScript patch network from a file)")
    return 0


def _check(ns: argparse.Namespace) -> int:
    from descriptors.contract import check_descriptor

    from mrsim.errors import MrsimError

    results = check_descriptor(_registry(), ns.name)
    if not results[0].ok:  # it cannot even be built: that one line is the answer
        raise MrsimError(results[0].detail)
    for r in results:
        print(f"{'ok  ' if r.ok else 'FAIL'} {r.check:<28} {r.detail}")
    failed = [r.check for r in results if not r.ok]
    if failed:
        raise MrsimError(f"descriptor '{ns.name}' fails the contract: {', '.join(failed)}")
    print(f"descriptor '{ns.name}' passes the contract")
    return 0


def _default_work_dir(name: str) -> Path:
    cache = Path(os.environ.get("MRSIM_CACHE", Path.home() / ".cache" / "mrsim"))
    return cache / "descriptors-train" / name


def _train(ns: argparse.Namespace) -> int:
    from descriptors.config import load_train_config
    from descriptors.train import train
    from descriptors.weights import WEIGHTS_DIR

    cfg = load_train_config(ns.config)
    if ns.quick:
        cfg = cfg.quick()
    work_dir = ns.work_dir or _default_work_dir(cfg.name + ("-quick" if ns.quick else ""))
    weights_dir = ns.weights_dir or (work_dir / "weights" if ns.quick else WEIGHTS_DIR)
    if ns.snapshot:
        from descriptors.train import export_snapshot

        print(f"{cfg.name}: wrote {export_snapshot(cfg, work_dir=work_dir, weights_dir=weights_dir)}")
        return 0
    extra = None
    if cfg.synthetic_world_pairs > 0:
        from mrsim.data.synth.patch_pairs import world_patch_pairs

        extra = world_patch_pairs(cfg.synthetic_world_pairs, seed=cfg.patch_data_seed, support_px=cfg.data.support_px)
    result = train(cfg, work_dir=work_dir, weights_dir=weights_dir, extra_pairs=extra, progress=not ns.no_progress)
    print(f"{result.name}: {result.steps} steps, {result.wall_s:.0f} s, {result.params:,} parameters -> {result.weights_file}")
    return 0


def _with_tfeat(names: list[str]):
    """The default registry plus a ``tfeat:PATH`` entry per such name (an evaluation check only)."""
    from descriptors.cnn import CnnDescriptor
    from descriptors.registry import DescriptorRegistry, register_classical, register_cnn
    from descriptors.tfeat import load_tfeat

    registry = DescriptorRegistry()
    register_classical(registry)
    register_cnn(registry)
    for name in names:
        if name.startswith("tfeat:"):
            path = name.split(":", 1)[1]
            registry.register(
                name, lambda p=path, n=name: CnnDescriptor(load_tfeat(p), name=n, binary=False, support_px=32.0),
                bits=128 * 32, binary=False, summary="TFeat (external weights)",
            )
    return registry


def _eval(ns: argparse.Namespace) -> int:
    from descriptors.evaluate import evaluate_descriptors
    from descriptors.hpatches import find_sequences, read_sequence

    requested = ns.descriptor or []
    registry = _with_tfeat(requested) if any(n.startswith("tfeat:") for n in requested) else _registry()
    names = _names(registry, ns.descriptor)
    sequences = [read_sequence(p) for root in ns.hpatches for p in find_sequences(root)]
    rows = evaluate_descriptors(registry, names, sequences, n_corners=ns.corners, protocol=ns.protocol)
    print(f"{len(sequences)} sequence(s): {', '.join(s.name for s in sequences)}; protocol {ns.protocol}")
    print(f"{'descriptor':<22} {'bits':>5} {'FPR95 %':>8} {'mAP':>6} {'match':>6}")
    for r in rows:
        print(f"{r['descriptor']:<22} {r['bits']:>5} {r['fpr95']:>8.2f} {r['map']:>6.3f} {r['match_acc']:>6.3f}")
    if ns.csv:
        _write_csv(ns.csv, rows, ("descriptor", "bits", "fpr95", "map", "match_acc"))
    return 0


def _bench(ns: argparse.Namespace) -> int:
    from descriptors.bench import BENCH_PATCHES, bench_descriptors

    registry = _registry()
    rows = bench_descriptors(registry, _names(registry, ns.descriptor))
    print(f"{'descriptor':<22} {'params':>10} {'ms/' + str(BENCH_PATCHES):>8} threads")
    for r in rows:
        print(f"{r['descriptor']:<22} {r['params']:>10,} {r['ms_per_500']:>8.1f} {r['threads']}")
    if ns.csv:
        _write_csv(ns.csv, rows, ("descriptor", "params", "ms_per_500"))
    return 0
