"""Training losses. Descriptors are rows of (N, D) tensors; row i of ``anchors`` and row i of
``positives`` show the same 3D point, every other pairing is a negative.

The distillation losses follow "Descriptor Distillation for Efficient Multi-Robot SLAM" (Guo et
al.): the student copies the teacher's *distances* between non-matching patches, which works
across different output dimensions, both for the real-valued descriptors (``L_Real``, teacher
distances scaled by ``lambda_r = 0.95``) and for their binarised forms (``L_Bin``, Hamming-like
distances scaled by ``lambda_b = D_s / D_t``, since a Hamming distance grows with the number of
bits). While training, the sign is replaced by the differentiable ``B = R / (|R| + 1e-5)``.

    L_distillation = L_Real + gamma * L_Bin
    L_basic        = L_T + alpha_B * L_B
    L_train        = L_basic + beta * L_distillation,   beta = 2
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

LAMBDA_R = 0.95
SOFT_SIGN_EPS = 1e-5
BETA = 2.0


def pairwise_distances(x: torch.Tensor, y: torch.Tensor, eps: float = 1e-8) -> torch.Tensor:
    """Euclidean distances (N, M) between rows, with a gradient that stays finite at 0."""
    sq = (x * x).sum(1, keepdim=True) + (y * y).sum(1)[None, :] - 2.0 * x @ y.T
    return torch.sqrt(sq.clamp_min(0.0) + eps)


def _off_diagonal(n: int, device=None) -> torch.Tensor:
    return ~torch.eye(n, dtype=torch.bool, device=device)


def triplet_hardest_loss(anchors: torch.Tensor, positives: torch.Tensor, margin: float = 1.0) -> torch.Tensor:
    """HardNet's loss: mean over i of max(0, margin + d(a_i, p_i) - min(d(a_i, p_j), d(a_j, p_i))),
    the hardest negative taken over j != i in the row and the column of the distance matrix."""
    d = pairwise_distances(anchors, positives)
    n = d.shape[0]
    pos = torch.diagonal(d)
    masked = d + torch.eye(n, dtype=d.dtype, device=d.device) * 1e6
    hardest = torch.minimum(masked.min(dim=1).values, masked.min(dim=0).values)
    return torch.relu(margin + pos - hardest).mean()


def binarisation_loss(descriptors: torch.Tensor) -> torch.Tensor:
    """L_B = mean over samples and components of (|R(k)| - 1)^2 = ||B - R||^2 / (N D) with B = sign(R)."""
    return (descriptors.abs() - 1.0).pow(2).mean()


def soft_sign(descriptors: torch.Tensor) -> torch.Tensor:
    """The differentiable binarisation used while training: B = R / (|R| + 1e-5)."""
    return descriptors / (descriptors.abs() + SOFT_SIGN_EPS)


def hard_sign(descriptors: torch.Tensor) -> torch.Tensor:
    """B(k) = -1 if R(k) <= 0 else 1."""
    return torch.where(descriptors > 0, 1.0, -1.0).to(descriptors.dtype)


def soft_hamming(x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """||b_i - b_j||^2 / 4 between rows of +-1 codes: exactly the Hamming distance for hard signs."""
    sq = (x * x).sum(1, keepdim=True) + (y * y).sum(1)[None, :] - 2.0 * x @ y.T
    return sq.clamp_min(0.0) / 4.0


def real_distillation_loss(
    student_a, student_p, teacher_a, teacher_p, lambda_r: float = LAMBDA_R
) -> torch.Tensor:
    """L_Real: mean over negative pairs (i != j) of (d_s(a_i, p_j) - lambda_r d_t(a_i, p_j))^2."""
    d_s = pairwise_distances(student_a, student_p)
    d_t = pairwise_distances(teacher_a, teacher_p)
    neg = _off_diagonal(d_s.shape[0], d_s.device)
    return (d_s - lambda_r * d_t)[neg].pow(2).mean()


def soft_sign_eps(descriptors: torch.Tensor, eps: float) -> torch.Tensor:
    """B = R / (|R| + eps); ``eps <= 0`` means 1 / sqrt(D), the size of a unit descriptor's component."""
    e = eps if eps > 0 else float(descriptors.shape[1]) ** -0.5
    return descriptors / (descriptors.abs() + e)


def binary_distillation_loss(student_a, student_p, teacher_a, teacher_p, eps: float = SOFT_SIGN_EPS) -> torch.Tensor:
    """L_Bin: mean over negative pairs of (h_s(a_i, p_j) - lambda_b h_t(a_i, p_j))^2, where h is
    the Hamming-like distance of the soft signs and lambda_b = D_s / D_t.

    ``eps`` is the student's soft-sign constant: the paper's 1e-5 makes B a hard sign on a unit
    descriptor (components ~ 1/sqrt(D)) whose gradient lives only on near-zero components
    (descriptors/README.md, "Why distillation did not help"); ``eps <= 0`` uses 1/sqrt(D)."""
    lambda_b = student_a.shape[1] / teacher_a.shape[1]
    h_s = soft_hamming(soft_sign_eps(student_a, eps), soft_sign_eps(student_p, eps))
    h_t = soft_hamming(soft_sign(teacher_a), soft_sign(teacher_p))
    neg = _off_diagonal(h_s.shape[0], h_s.device)
    return (h_s - lambda_b * h_t)[neg].pow(2).mean()


def distillation_loss(student_a, student_p, teacher_a, teacher_p, gamma: float) -> torch.Tensor:
    """L_distillation = L_Real + gamma * L_Bin."""
    return real_distillation_loss(student_a, student_p, teacher_a, teacher_p) + gamma * (
        binary_distillation_loss(student_a, student_p, teacher_a, teacher_p)
    )


def sos_regulariser(anchors: torch.Tensor, positives: torch.Tensor, k: int = 8) -> torch.Tensor:
    """SOSNet's second-order similarity: for each i, over its k nearest neighbours j (in anchor or
    positive space), sqrt(sum_j (d(a_i, a_j) - d(p_i, p_j))^2); mean over i."""
    n = anchors.shape[0]
    k = min(k, n - 1)
    d_a = pairwise_distances(anchors, anchors)
    d_p = pairwise_distances(positives, positives)
    big = torch.eye(n, dtype=d_a.dtype, device=d_a.device) * 1e6
    with torch.no_grad():
        nn_a = torch.topk(d_a + big, k, dim=1, largest=False).indices
        nn_p = torch.topk(d_p + big, k, dim=1, largest=False).indices
        mask = torch.zeros(n, n, dtype=torch.bool, device=d_a.device)
        mask.scatter_(1, nn_a, True)
        mask.scatter_(1, nn_p, True)
    diff = (d_a - d_p).pow(2) * mask
    return torch.sqrt(diff.sum(dim=1) + 1e-8).mean()


def hynet_loss(
    anchors: torch.Tensor,
    positives: torch.Tensor,
    margin: float = 1.2,
    alpha: float = 0.9,
    gamma: float = 0.1,
) -> torch.Tensor:
    """HyNet-style loss: a triplet margin on a hybrid similarity (alpha * inner product - (1 -
    alpha) * L2 distance) with the hardest in-batch negative, plus gamma * mean positive L2."""
    inner = anchors @ positives.T
    dist = pairwise_distances(anchors, positives)
    sim = alpha * inner - (1.0 - alpha) * dist
    n = sim.shape[0]
    pos = torch.diagonal(sim)
    masked = sim - torch.eye(n, dtype=sim.dtype, device=sim.device) * 1e6
    hardest = torch.maximum(masked.max(dim=1).values, masked.max(dim=0).values)
    return torch.relu(margin - pos + hardest).mean() + gamma * torch.diagonal(dist).mean()


@dataclass(frozen=True)
class LossWeights:
    alpha_b: float = 0.1  # weight of L_B in L_basic
    beta: float = BETA  # weight of L_distillation in L_train
    gamma: float = 0.001  # weight of L_Bin inside L_distillation (L_Bin is in squared bits)
    margin: float = 1.0  # triplet margin
    sos_weight: float = 1.0  # SOSNet: weight of the second-order term
    bin_soft_sign_eps: float = SOFT_SIGN_EPS  # student soft sign in L_Bin; <= 0: 1/sqrt(D)


def training_loss(
    kind: str,
    student_a: torch.Tensor,
    student_p: torch.Tensor,
    weights: LossWeights,
    teacher_a: torch.Tensor | None = None,
    teacher_p: torch.Tensor | None = None,
) -> dict[str, torch.Tensor]:
    """The total loss of one batch for a loss ``kind``, with its terms for logging.

    kinds: ``triplet`` (HardNet), ``sos`` (SOSNet), ``hynet`` (HyNet), ``basic`` (L_basic),
    ``distill`` (L_train = L_basic + beta * L_distillation; needs the teacher's descriptors).
    """
    terms: dict[str, torch.Tensor] = {}
    if kind == "triplet":
        terms["L_T"] = triplet_hardest_loss(student_a, student_p, weights.margin)
        total = terms["L_T"]
    elif kind == "sos":
        terms["L_T"] = triplet_hardest_loss(student_a, student_p, weights.margin)
        terms["L_SOS"] = sos_regulariser(student_a, student_p)
        total = terms["L_T"] + weights.sos_weight * terms["L_SOS"]
    elif kind == "hynet":
        terms["L_H"] = hynet_loss(student_a, student_p)
        total = terms["L_H"]
    elif kind in ("basic", "distill"):
        terms["L_T"] = triplet_hardest_loss(student_a, student_p, weights.margin)
        # unit-norm descriptors scaled by sqrt(D): a perfect sign code then has |R(k)| = 1
        scale = float(student_a.shape[1]) ** 0.5
        terms["L_B"] = binarisation_loss(scale * torch.cat([student_a, student_p]))
        total = terms["L_T"] + weights.alpha_b * terms["L_B"]
        if kind == "distill":
            if teacher_a is None or teacher_p is None:
                raise ValueError("the distill loss needs the teacher's descriptors")
            terms["L_Real"] = real_distillation_loss(student_a, student_p, teacher_a, teacher_p)
            terms["L_Bin"] = binary_distillation_loss(
                student_a, student_p, teacher_a, teacher_p, weights.bin_soft_sign_eps)
            total = total + weights.beta * (terms["L_Real"] + weights.gamma * terms["L_Bin"])
    else:
        raise ValueError(f"unknown loss kind {kind!r}")
    terms["total"] = total
    return terms
