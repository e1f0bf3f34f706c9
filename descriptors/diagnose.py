"""Loss-scale diagnostics of distillation: each term's value and the norm of its gradient with
respect to the student's parameters, on a few training batches, for a fresh and a trained student.

    python -m descriptors.diagnose --pairs ROOT/data/train_pairs.npz --teacher hardtfeat128 \\
        [--student descriptors/weights/student64-nodistill.pt] [--batches 4]

It prints the teacher's distance and Hamming scales (positives / negatives), then per student
and per reading of the teacher (raw, centred) the terms L_T, alpha_B L_B, beta L_Real and
beta gamma L_Bin (paper's eps and eps = 1/sqrt(D)). A term whose gradient is tens of times L_T's
and changes several-fold from batch to batch drives the training with noise; one a few percent
of L_T's does nothing. This is how descriptors/README.md's "Why distillation did not help" was
measured.
"""

from __future__ import annotations

import argparse

import numpy as np


def _batches(point_ids: np.ndarray, n: int, size: int) -> list[np.ndarray]:
    from descriptors.patchdata import unique_point_batches

    rng = np.random.default_rng(np.random.SeedSequence(0))
    return [b for b, _ in zip(unique_point_batches(point_ids, size, rng), range(n))]


def _grad_norm(value, params) -> float:
    import torch

    grads = torch.autograd.grad(value, params, retain_graph=True, allow_unused=True)
    return float(torch.sqrt(sum((g * g).sum() for g in grads if g is not None)))


def main(argv: list[str] | None = None) -> int:
    import torch

    from descriptors import losses as L
    from descriptors.cnn import describe_patches
    from descriptors.nets import build_net
    from descriptors.train import centred_codes
    from descriptors.weights import WEIGHTS_DIR, load_weights, weights_path

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", required=True, help="a train_pairs.npz written by the training")
    parser.add_argument("--teacher", default="hardtfeat128")
    parser.add_argument("--student", default=str(WEIGHTS_DIR / "student64-nodistill.pt"))
    parser.add_argument("--batches", type=int, default=4)
    parser.add_argument("--batch-size", type=int, default=128)
    ns = parser.parse_args(argv)
    torch.set_num_threads(1)
    weights = L.LossWeights()
    with np.load(ns.pairs) as z:
        anchors, positives, ids = z["anchors"], z["positives"], z["point_ids"]
    batches = _batches(ids, ns.batches, ns.batch_size)
    index = np.concatenate(batches)
    teacher, _ = load_weights(weights_path(ns.teacher))
    codes = []
    for patches in (anchors[index], positives[index]):
        d = torch.from_numpy(describe_patches(teacher, patches))
        codes.append(torch.nn.functional.normalize(d, dim=1))
    readings = {"raw": tuple(codes), "centred": centred_codes(*codes)}
    n = ns.batch_size
    neg = ~torch.eye(n, dtype=torch.bool)
    print(f"teacher {ns.teacher}: mean code norm {float(torch.cat(codes).mean(0).norm()):.3f}")
    for name, (ta, tp) in readings.items():
        d, h = L.pairwise_distances(ta[:n], tp[:n]), L.soft_hamming(L.hard_sign(ta[:n]), L.hard_sign(tp[:n]))
        print(f"  {name:<8} L2 pos {float(d.diag().mean()):.3f} neg {float(d[neg].mean()):.3f}; "
              f"Hamming pos {float(h.diag().mean()):.1f} neg {float(h[neg].mean()):.1f} of {ta.shape[1]}")
    students = {"fresh": build_net("student", 64), "trained": load_weights(ns.student)[0]}
    for sname, net in students.items():
        net.train()
        params = list(net.parameters())
        table: dict[str, list[tuple[float, float]]] = {}
        for k, b in enumerate(batches):
            batch = torch.from_numpy(np.concatenate([anchors[b], positives[b]])).unsqueeze(1).float()
            out = net(batch)
            sa, sp = out[:n], out[n:]
            terms = {"L_T": L.triplet_hardest_loss(sa, sp),
                     "alpha_B L_B": weights.alpha_b * L.binarisation_loss(8.0 * torch.cat([sa, sp]))}
            for rname, (ta, tp) in readings.items():
                ta, tp = ta[k * n:(k + 1) * n], tp[k * n:(k + 1) * n]
                terms[f"beta L_Real ({rname})"] = weights.beta * L.real_distillation_loss(sa, sp, ta, tp)
                for eps_name, eps in (("eps 1e-5", L.SOFT_SIGN_EPS), ("eps 1/sqrt(D)", 0.0)):
                    terms[f"beta gamma L_Bin ({rname}, {eps_name})"] = (
                        weights.beta * weights.gamma * L.binary_distillation_loss(sa, sp, ta, tp, eps))
            for key, value in terms.items():
                table.setdefault(key, []).append((float(value.detach()), _grad_norm(value, params)))
        print(f"student {sname}:")
        for key, values in table.items():
            v = np.array(values)
            print(f"  {key:<40} value {v[:, 0].mean():8.4f}   |grad| {v[:, 1].mean():9.4f} "
                  f"(batches {v[:, 1].min():.4f} .. {v[:, 1].max():.4f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
