"""Every evaluation set we hold, in one call: HPatches v_churchill and Oxford graf (FPR95, both
protocols) and real EuRoC V1_01 stereo frames (matches, essential-matrix inliers, correct
matches). The data lives outside the repository (``../shared/data``); nothing here trains."""

from __future__ import annotations

from pathlib import Path

from descriptors.errors import DescriptorError

PLANAR_SETS = {"churchill": "hpatches/v_churchill", "graf": "oxford_graf"}
EUROC_SET = "euroc_v101_micro"
SUITE_CORNERS = 1000  # per planar reference image, as in descriptors/README.md


def default_data_root() -> Path:
    """``$MRSIM_SHARED_DATA``, else ``../shared/data`` beside the repository."""
    import os

    env = os.environ.get("MRSIM_SHARED_DATA")
    return Path(env) if env else Path(__file__).resolve().parents[2] / "shared" / "data"


def missing_sets(data_root: str | Path) -> list[str]:
    root = Path(data_root)
    wanted = [*PLANAR_SETS.values(), EUROC_SET]
    return [str(root / w) for w in wanted if not (root / w).is_dir()]


class Suite:
    """The evaluation sets read once; :meth:`evaluate` a descriptor on all of them."""

    def __init__(self, data_root: str | Path, *, stereo_every: int = 5) -> None:
        from descriptors.hpatches import read_sequence
        from descriptors.realpairs import read_stereo_frames

        missing = missing_sets(data_root)
        if missing:
            raise DescriptorError(f"evaluation data not found: {', '.join(missing)}")
        root = Path(data_root)
        self.planar = {k: read_sequence(root / v) for k, v in PLANAR_SETS.items()}
        self.stereo = read_stereo_frames(root / EUROC_SET, every=stereo_every)

    def evaluate(self, descriptor, *, n_corners: int = SUITE_CORNERS) -> dict[str, float]:
        """Flat metrics: ``<set>_<protocol>_fpr95`` (percent, mean over views) and
        ``euroc_{matches,inliers,correct,precision}`` (mean per stereo pair)."""
        import numpy as np

        from descriptors.evaluate import PROTOCOLS, evaluate_on_sequence
        from descriptors.realpairs import evaluate_stereo

        out: dict[str, float] = {}
        for key, sequence in self.planar.items():
            for protocol in PROTOCOLS:
                rows = evaluate_on_sequence(descriptor, sequence, n_corners=n_corners, protocol=protocol)
                out[f"{key}_{protocol}_fpr95"] = float(np.mean([r["fpr95"] for r in rows]))
        out.update({f"euroc_{k}": v for k, v in evaluate_stereo(descriptor, self.stereo).items() if k != "pairs"})
        return out
