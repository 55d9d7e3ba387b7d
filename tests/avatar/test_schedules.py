import pytest

from pfavatar.avatar.schedules import ScheduleConfig, int_at, value_at
from pfavatar.config import from_dict
from pfavatar.errors import ConfigError


def test_constant():
    assert value_at(0.3, 0, 100) == 0.3 and value_at(0.3, 99, 100) == 0.3


def test_linear_interpolates_and_holds_ends():
    s = ScheduleConfig("linear", ((0.2, 1.0), (0.6, 3.0)))
    assert value_at(s, 0, 100) == 1.0
    assert value_at(s, 40, 100) == pytest.approx(2.0)
    assert value_at(s, 100, 100) == 3.0


def test_step_resolution_list():
    s = ScheduleConfig("step", ((0.0, 64), (0.25, 128), (0.5, 256), (0.75, 512)))
    assert [int_at(s, k, 100) for k in (0, 24, 25, 60, 99)] == [64, 64, 128, 256, 512]


def test_absolute_steps():
    s = ScheduleConfig("step", ((0, 1.0), (10, 2.0)), unit="step")
    assert value_at(s, 9, 1000) == 1.0 and value_at(s, 10, 1000) == 2.0


def test_cosine_midpoint():
    s = ScheduleConfig("cosine", ((0.0, 0.0), (1.0, 1.0)))
    assert value_at(s, 50, 100) == pytest.approx(0.5)
    assert value_at(s, 25, 100) < 0.25


def test_unsorted_points_rejected_by_config():
    from dataclasses import dataclass

    from pfavatar.avatar.schedules import Schedulable

    @dataclass(frozen=True)
    class C:
        lr: Schedulable = 1.0

    assert from_dict(C, {"lr": {"kind": "step", "points": [[0, 1], [0.5, 2]]}}).lr.kind == "step"
    with pytest.raises(ConfigError):
        from_dict(C, {"lr": {"kind": "step", "points": [[0.5, 1], [0.1, 2]]}})
