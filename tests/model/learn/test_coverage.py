"""Tests for model/learn/coverage.py."""

from __future__ import annotations

from datetime import datetime, timedelta, timezone

import numpy as np

from ndfield.model.inputs.conditions import HourConditions
from ndfield.model.learn.coverage import TrainingCoverage
from ndfield.model.learn.preprocess import FeatureRanges


def _hours(alt, az, dni, dhi):
    start = datetime(2026, 3, 1, tzinfo=timezone.utc)
    times = [start + timedelta(hours=i) for i in range(len(alt))]
    return HourConditions(times, np.array(alt), np.array(az), np.array(dni), np.array(dhi))


def test_hour_inside_training_domain_is_not_flagged_and_outside_is():
    rng = np.random.default_rng(0)
    n = 300
    train = _hours(
        rng.uniform(10, 45, n),
        rng.uniform(100, 260, n),
        rng.uniform(0, 800, n),
        rng.uniform(30, 250, n),
    )
    coverage = TrainingCoverage.from_conditions(train, FeatureRanges())
    query = _hours([30.0, 70.0], [180.0, 180.0], [400.0, 400.0], [100.0, 100.0])
    distance, flag = coverage.assess(query, FeatureRanges())
    assert not flag[0] and flag[1]
    assert distance[1] > distance[0]


def test_round_trip_through_dict():
    train = _hours(
        [10.0, 20.0, 30.0], [150.0, 180.0, 210.0], [0.0, 500.0, 800.0], [50.0, 100.0, 120.0]
    )
    coverage = TrainingCoverage.from_conditions(train, FeatureRanges())
    back = TrainingCoverage.from_dict(coverage.to_dict())
    np.testing.assert_array_equal(back.points, coverage.points)
    assert back.spacing == coverage.spacing
