"""Ship a trained weights file under a registered name, with its model card.

    python -m descriptors.ship --weights ROOT/weights/RUN.pt --name student64 \\
        [--result ROOT/RUN/result.json] [--note "why this model"]

The network and its training metadata are copied unchanged; only the stored name (and the name
in the card) become ``--name``. ``--result`` adds the run's evaluation-suite figures to the card.
``--keep-as NAME-v1`` first copies the weights file now shipped as ``--name`` byte for byte, so
that its digest (what sweeps record for a run's weights) still names the old weights.
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

from descriptors.atomic import atomic_path, atomic_write_text
from descriptors.errors import DescriptorError
from descriptors.weights import WEIGHTS_DIR


def _write_text(path: Path, text: str) -> None:
    atomic_write_text(path, text)


def keep_as(name: str, new_name: str, note: str, weights_dir: Path = WEIGHTS_DIR) -> Path:
    """Copy ``<name>.pt`` byte for byte to ``<new_name>.pt`` and its card with ``note`` on top."""
    src = weights_dir / f"{name}.pt"
    if not src.is_file():
        raise DescriptorError(f"--keep-as: weights file not found: {src}")
    dst = weights_dir / f"{new_name}.pt"
    if dst.exists():
        raise DescriptorError(f"--keep-as: {dst} exists already; it is never overwritten")
    card = src.with_suffix(".md")
    body = card.read_text() if card.is_file() else ""
    body = body.replace(f"# {name}\n", "", 1)
    _write_text(dst.with_suffix(".md"), f"# {new_name}\n\n{note}\n\n{body}")
    with atomic_path(dst) as tmp:
        shutil.copyfile(src, tmp)
    return dst


def ship(weights: Path, name: str, *, result: Path | None = None, note: str = "",
         weights_dir: Path = WEIGHTS_DIR) -> Path:
    """Write ``weights_dir/<name>.pt`` (the network of ``weights``) and ``<name>.md``."""
    import torch

    from descriptors.train import write_model_card
    from descriptors.weights import atomic_torch_save

    if not Path(weights).is_file():
        raise DescriptorError(f"--weights: file not found: {weights}")
    blob = torch.load(weights, map_location="cpu", weights_only=True)
    trained_as = blob["name"]
    blob["name"] = name
    meta = dict(blob["meta"])
    meta["config"] = {**meta["config"], "name": name}
    meta["trained_as"] = trained_as
    blob["meta"] = meta
    out = weights_dir / f"{name}.pt"
    atomic_torch_save(blob, out)
    card = out.with_suffix(".md")
    write_model_card(card, meta)
    extra = [f"- trained as `{trained_as}` ({Path(weights).name}); shipped as `{name}`"]
    if note:
        extra += ["", note]
    if result is not None:
        row = json.loads(Path(result).read_text())
        extra += ["", "## Evaluation (descriptors/evalsuite.py, shipped weights, one thread)", "",
                  "| metric | value |", "|---|---|"]
        extra += [f"| {k} | {v:.3f} |" for k, v in sorted(row.items())
                  if isinstance(v, float) and k != "wall_s"]
    _write_text(card, card.read_text() + "\n".join(extra) + "\n")
    return out


def main(argv: list[str] | None = None) -> int:
    import sys

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--weights", type=Path, required=True)
    parser.add_argument("--name", required=True)
    parser.add_argument("--result", type=Path, help="the run's result.json (python -m descriptors.ablation)")
    parser.add_argument("--note", default="", help="a paragraph for the model card")
    parser.add_argument("--keep-as", help="first keep the weights now shipped as --name under this name")
    parser.add_argument("--keep-note", default="", help="a paragraph for the kept model's card")
    ns = parser.parse_args(argv)
    try:
        if ns.keep_as:
            print(f"kept {keep_as(ns.name, ns.keep_as, ns.keep_note)}")
        print(f"shipped {ship(ns.weights, ns.name, result=ns.result, note=ns.note)}")
    except DescriptorError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
