"""The training targets named by the command line and campaign files are the library's."""

from __future__ import annotations

from ndfield.campaign import config
from ndfield.commands import train
from ndfield.model.learn.crude.base import TARGETS
from ndfield.model.learn.workflow import TrainOptions


def test_every_place_offers_the_library_targets_with_one_default():
    assert set(train.TARGETS) == set(config._TARGETS) == set(TARGETS)
    assert TrainOptions().target == train.TARGETS[0] == config.RoomSpec("r", ".", ".").target


def test_the_train_summary_names_a_fit_without_held_out_days():
    info = {
        "target": "path_gains", "training_hours": 9, "ridge_h": 10.0,
        "pooled_gains": {"diffuse": 0.8, "sun_bounce": 1.0, "sun_direct": 0.9},
    }  # fmt: skip
    assert "no day held out" in train._summary({**info, "best_validation_loss": None}, "")
    assert "held-out log10 MSE 0.0123" in train._summary(
        {**info, "best_validation_loss": 0.0123}, ""
    )
