"""The training targets named by the command line and campaign files are the library's."""

from __future__ import annotations

from ndfield.campaign import config
from ndfield.commands import train
from ndfield.model.learn.crude_base import TARGETS
from ndfield.model.learn.workflow import TrainOptions


def test_every_place_offers_the_library_targets_with_one_default():
    assert set(train.TARGETS) == set(config._TARGETS) == set(TARGETS)
    assert TrainOptions().target == train.TARGETS[0] == config.RoomSpec("r", ".", ".").target
