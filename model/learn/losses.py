"""Training losses: solid-angle-weighted MSE plus lambda times the relative error ratio.

Liu (2019, §5.4) trains on ``MSE + lambda * RER`` with lambda = 10, where
``RER = sqrt(sum (y - t)^2 / sum t^2)`` and each equirectangular pixel is
weighted by its solid angle, so the polar rows (tiny solid angle, many pixels)
do not dominate.  Here both terms carry the weights.
"""

from __future__ import annotations

import torch

__all__ = ["weighted_mse", "weighted_rer", "mse_plus_rer"]


def weighted_mse(pred: torch.Tensor, target: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    """Sum(w (y - t)^2) / sum(w); weights are solid angles [sr] or any positive values."""
    return (weight * (pred - target) ** 2).sum() / weight.sum().clamp_min(1e-30)


def weighted_rer(pred: torch.Tensor, target: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    """sqrt(sum(w (y - t)^2) / sum(w t^2)) - the relative error ratio."""
    num = (weight * (pred - target) ** 2).sum()
    den = (weight * target**2).sum().clamp_min(1e-30)
    return torch.sqrt(num / den + 1e-30)


def mse_plus_rer(
    pred: torch.Tensor, target: torch.Tensor, weight: torch.Tensor, rer_weight: float = 10.0
) -> torch.Tensor:
    """Liu's training loss: weighted MSE + ``rer_weight`` × weighted RER (lambda = 10)."""
    return weighted_mse(pred, target, weight) + rer_weight * weighted_rer(pred, target, weight)
