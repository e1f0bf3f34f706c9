"""TFeat and HardTFeat: published 128-D descriptors trained on the real UBC (Brown) patches.

``load_tfeat(path)`` reads the original vbalnt/tfeat ``.params`` state dicts and
``load_hardtfeat(path)`` the affnet ``HardTFeat.pth`` checkpoint (``{epoch, state_dict}``), both
with ``weights_only=True``. :func:`convert_external` writes them in the project's weights format
with a model card that carries their origin and MIT licence notice; the converted files are the
registered descriptors ``tfeat128`` and ``hardtfeat128``.
"""

from __future__ import annotations

from pathlib import Path

import torch

from descriptors.errors import DescriptorError
from descriptors.nets import HardTFeat, TFeat

__all__ = ["TFeat", "HardTFeat", "load_tfeat", "load_hardtfeat", "convert_external", "EXTERNAL_MODELS"]

_MIT = (
    'Permission is hereby granted, free of charge, to any person obtaining a copy of this software '
    'and associated documentation files (the "Software"), to deal in the Software without restriction, '
    'including without limitation the rights to use, copy, modify, merge, publish, distribute, '
    'sublicense, and/or sell copies of the Software, and to permit persons to whom the Software is '
    'furnished to do so, subject to the following conditions:\n\nThe above copyright notice and this '
    'permission notice shall be included in all copies or substantial portions of the Software.\n\n'
    'THE SOFTWARE IS PROVIDED "AS IS", WITHOUT WARRANTY OF ANY KIND, EXPRESS OR IMPLIED, INCLUDING BUT '
    'NOT LIMITED TO THE WARRANTIES OF MERCHANTABILITY, FITNESS FOR A PARTICULAR PURPOSE AND '
    'NONINFRINGEMENT. IN NO EVENT SHALL THE AUTHORS OR COPYRIGHT HOLDERS BE LIABLE FOR ANY CLAIM, '
    'DAMAGES OR OTHER LIABILITY, WHETHER IN AN ACTION OF CONTRACT, TORT OR OTHERWISE, ARISING FROM, '
    'OUT OF OR IN CONNECTION WITH THE SOFTWARE OR THE USE OR OTHER DEALINGS IN THE SOFTWARE.'
)

# registered name -> (architecture, source file under the shared data folder, origin, copyright)
EXTERNAL_MODELS: dict[str, tuple[str, str, str, str]] = {
    "tfeat128": (
        "tfeat", "weights_tfeat/tfeat-liberty.params",
        "vbalnt/tfeat, pretrained-models/tfeat-liberty.params (Balntas et al., BMVC 2016: TFeat "
        "trained with a triplet loss on the UBC/Brown Liberty patches)",
        "Copyright (c) 2018 Vassileios Balntas",
    ),
    "hardtfeat128": (
        "hardtfeat", "weights_hardtfeat/HardTFeat.pth",
        "ducha-aiki/affnet, HardTFeat.pth (Mishkin et al.: the TFeat layout trained with the HardNet "
        "loss on the UBC/Brown patches)",
        "Copyright (c) 2018 Dmytro Mishkin",
    ),
}


def _read_state(path: Path, what: str) -> dict:
    path = Path(path)
    if not path.is_file():
        raise DescriptorError(f"{what} weights file not found: {path}")
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - any unpickling failure means a foreign file
        raise DescriptorError(f"{what} weights file {path} is corrupt ({type(exc).__name__})") from None
    if isinstance(state, dict) and isinstance(state.get("state_dict"), dict):
        state = state["state_dict"]
    if not isinstance(state, dict):
        raise DescriptorError(f"{path} is not a {what} state dict (got {type(state).__name__})")
    return state


def _load(net, path: Path, what: str):
    state = _read_state(path, what)
    # affnet's checkpoint also carries its SIFT module's fixed filters, which HardTFeat has no use for
    state = {k: v for k, v in state.items() if not k.startswith("SIFT.")}
    try:
        net.load_state_dict(state)
    except (RuntimeError, TypeError, AttributeError) as exc:
        raise DescriptorError(f"{path} is not a {what} state dict: {str(exc).splitlines()[0]}") from None
    return net.eval()


def load_tfeat(path: str | Path) -> TFeat:
    return _load(TFeat(), Path(path), "TFeat")


def load_hardtfeat(path: str | Path) -> HardTFeat:
    return _load(HardTFeat(), Path(path), "HardTFeat")


def convert_external(name: str, data_root: str | Path, weights_dir: Path | None = None) -> Path:
    """Convert the published weights behind ``name`` (a key of :data:`EXTERNAL_MODELS`) found under
    ``data_root`` into ``<weights_dir>/<name>.pt`` plus its model card; returns the weights file."""
    from descriptors.errors import did_you_mean
    from descriptors.nets import count_parameters
    from descriptors.weights import WEIGHTS_DIR, WeightsInfo, save_weights

    if name not in EXTERNAL_MODELS:
        raise DescriptorError(
            f"unknown external model '{name}'{did_you_mean(name, EXTERNAL_MODELS)}; known: {', '.join(EXTERNAL_MODELS)}"
        )
    arch, relative, origin, copyright_line = EXTERNAL_MODELS[name]
    source = Path(data_root) / relative
    net = load_tfeat(source) if arch == "tfeat" else load_hardtfeat(source)
    folder = weights_dir or WEIGHTS_DIR
    out = folder / f"{name}.pt"
    meta = {"origin": origin, "licence": "MIT", "copyright": copyright_line, "source_file": Path(relative).name,
            "params": count_parameters(net)}
    save_weights(out, net, WeightsInfo(name, arch, 128, 32.0, meta))
    card = [
        f"# {name}",
        "",
        f"Converted, unchanged, from published weights: {origin}. 128-D float32, "
        f"{meta['params']:,} parameters, 32x32 grey patches cut from a 32 px support around each corner "
        + ("(raw tanh output, not L2-normalised, as trained)." if arch == "tfeat" else "(L2-normalised output)."),
        "",
        "Trained by its authors on real photographs (the UBC/Brown patch sets), none of them HPatches, Oxford, "
        "EuRoC or an image that textures mrsim's world. Converted with "
        f"`python -c \"from descriptors.tfeat import convert_external; convert_external('{name}', '../shared/data')\"`.",
        "",
        "## Licence (MIT)",
        "",
        copyright_line,
        "",
        _MIT,
    ]
    tmp = out.with_suffix(".md.tmp")
    tmp.write_text("\n".join(card) + "\n")
    tmp.replace(out.with_suffix(".md"))
    return out
