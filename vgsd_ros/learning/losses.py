"""The contrastive losses of VGSD, one home each."""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F

EPS = 1e-6


def same_ids(ids: torch.Tensor) -> torch.Tensor:
    """B × B: whether rows i and j carry the same id (the same episode)."""
    return ids[:, None] == ids[None, :]


def skill_infonce_loss(p_now: torch.Tensor, q_future: torch.Tensor, same_episode: torch.Tensor) -> torch.Tensor:
    """InfoNCE between the skill of x_t and the skill of its partner x_s (a future x_{t+k}, or any
    other frame of the episode: ``skill_pairs``).

    The critic is the probability that both codes agree, ``p_i · q_j``. Its denominator is
    ``p_i · Σ_j q_j``, so the loss also spreads the partners' codes over the skills (no collapse).
    Partners from the same episode other than the true one are left out of the negatives.
    """
    logits = torch.log(p_now @ q_future.T + EPS)
    negatives_mask = same_episode & ~torch.eye(len(p_now), dtype=torch.bool, device=p_now.device)
    logits = logits.masked_fill(negatives_mask, float("-inf"))
    target = torch.arange(len(p_now), device=p_now.device)
    return F.cross_entropy(logits, target)


def value_infonce_loss(
    phi: torch.Tensor,
    psi: torch.Tensor,
    same_episode: torch.Tensor,
    temperature: float,
    extra_negatives: torch.Tensor | None = None,
    extra_weight: float = 1.0,
    past: torch.Tensor | None = None,
    has_past: torch.Tensor | None = None,
) -> torch.Tensor:
    """Cosine InfoNCE: the true future is the positive, futures of other trajectories negatives.

    ``phi`` and ``psi`` are unit vectors (B × d). ``extra_negatives`` (M × d) are further futures
    that count only as negatives for every anchor, each weighted by ``extra_weight`` in the
    denominator: the agent-data adaptation passes the futures the agent reached. ``past`` (B × d)
    gives each anchor one hard negative from its own trajectory, a state before x_t (where
    ``has_past``): the positive must lie *ahead*, so the value says which way the prior moves.
    """
    logits = phi @ psi.T / temperature
    negatives_mask = same_episode & ~torch.eye(len(phi), dtype=torch.bool, device=phi.device)
    logits = logits.masked_fill(negatives_mask, float("-inf"))
    if extra_negatives is not None and len(extra_negatives):
        extra = phi @ extra_negatives.T / temperature + math.log(extra_weight)
        logits = torch.cat([logits, extra], dim=1)
    if past is not None:
        own_past = ((phi * past).sum(-1, keepdim=True) / temperature).masked_fill(~has_past[:, None], float("-inf"))
        logits = torch.cat([logits, own_past], dim=1)
    target = torch.arange(len(phi), device=phi.device)
    return F.cross_entropy(logits, target)


def negatives_only_loss(
    phi: torch.Tensor, psi: torch.Tensor, is_negative: torch.Tensor, temperature: float
) -> torch.Tensor:
    """The agent-data adaptation term: lower phi(x, z)ᵀpsi(x') for futures x' this anchor did not reach.

    A log-sum-exp over the negatives only (no positive from agent data), so the value model never
    learns that the agent's own behaviour is good; it only stops rating unrelated states highly
    from the states the agent visits.
    """
    logits = (phi @ psi.T / temperature).masked_fill(~is_negative, float("-inf"))
    has_neg = is_negative.any(dim=1)
    if not has_neg.any():
        return phi.sum() * 0.0
    return torch.logsumexp(logits[has_neg], dim=1).mean()
