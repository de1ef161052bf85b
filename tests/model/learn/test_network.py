"""Tests for model/learn/network.py and model/learn/losses.py."""

from __future__ import annotations

import pytest
import torch

from ndfield.model.learn.losses import mse_plus_rer, weighted_mse, weighted_rer
from ndfield.model.learn.network import NetworkShape, TwoBranchDense


def test_paper_shape_parameter_count():
    net = TwoBranchDense(NetworkShape())
    count = sum(p.numel() for p in net.parameters())
    # 8*600+600 + 3*(600*600+600) + (1*400+400) + (1000*600+600) + (600+1)
    expected = 5400 + 3 * 360600 + 800 + 600600 + 601
    assert count == expected


def test_forward_shapes_with_and_without_sun_branch():
    room = torch.rand(7, 8)
    sun = torch.rand(7, 1)
    assert TwoBranchDense(NetworkShape(32, 2, 16, 32))(room, sun).shape == (7,)
    no_sun = TwoBranchDense(NetworkShape(32, 2, 0, 32))
    assert no_sun.sun is None and no_sun(room).shape == (7,)


def test_missing_sun_feature_is_an_error():
    with pytest.raises(ValueError):
        TwoBranchDense(NetworkShape(8, 1, 4, 8))(torch.rand(2, 8))


def test_losses_on_known_values():
    pred = torch.tensor([1.0, 2.0])
    target = torch.tensor([1.0, 4.0])
    weight = torch.tensor([1.0, 3.0])
    assert weighted_mse(pred, target, weight).item() == pytest.approx(3.0)
    assert weighted_rer(pred, target, weight).item() == pytest.approx((12 / 49) ** 0.5)
    total = mse_plus_rer(pred, target, weight, rer_weight=10.0).item()
    assert total == pytest.approx(3.0 + 10 * (12 / 49) ** 0.5)


def test_perfect_prediction_has_zero_loss():
    t = torch.rand(50)
    assert mse_plus_rer(t, t, torch.ones(50)).item() == pytest.approx(0.0, abs=1e-6)
