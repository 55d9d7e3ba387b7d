"""Scalars that change over training: learning rates, loss weights, timestep range, resolution.

A schedulable option in the config is either a plain number (constant) or a mapping
`{kind: linear | step | cosine, points: [[where, value], ...], unit: fraction | step}`.
`where` is a fraction of the run (default, so one schedule serves a 300-step demo and a
10k-step run) or an absolute step. `linear`/`cosine` interpolate between points and hold the
end values outside them; `step` holds each value from its point until the next.
`Schedulable[Annotated[float, Gt(0)]]` bounds the constant and every scheduled value alike.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from typing import Annotated, Generic, Literal, TypeVar, Union

from annotated_types import Ge

V = TypeVar("V", bound=float)  # the scheduled value, with its bounds


@dataclass(frozen=True)
class ScheduleConfig(Generic[V]):
    """A piecewise schedule over training."""

    kind: Literal["linear", "step", "cosine"] = "linear"  # interpolation between points
    points: tuple[tuple[Annotated[float, Ge(0)], V], ...] = ((0.0, 1.0),)  # [where, value] pairs, sorted by where
    unit: Literal["fraction", "step"] = "fraction"  # `where` as a fraction of the run or an absolute step

    def __post_init__(self):
        if not self.points:
            raise ValueError("a schedule needs at least one point")
        wheres = [p[0] for p in self.points]
        if wheres != sorted(wheres):
            raise ValueError(f"schedule points must be sorted by position, got {list(self.points)}")


Schedulable = Union[V, ScheduleConfig[V]]


def value_at(spec: Schedulable, step: int, total_steps: int) -> float:
    """The value of a schedulable option at `step` of a run of `total_steps` steps."""
    if not isinstance(spec, ScheduleConfig):
        return float(spec)
    pos = step / max(1, total_steps) if spec.unit == "fraction" else float(step)
    wheres = [p[0] for p in spec.points]
    values = [p[1] for p in spec.points]
    i = bisect.bisect_right(wheres, pos)
    if i == 0:
        return float(values[0])
    if i == len(wheres) or spec.kind == "step":
        return float(values[i - 1])
    w0, w1, v0, v1 = wheres[i - 1], wheres[i], values[i - 1], values[i]
    f = (pos - w0) / max(w1 - w0, 1e-12)
    if spec.kind == "cosine":
        f = 0.5 - 0.5 * math.cos(math.pi * f)
    return float(v0 + f * (v1 - v0))


def int_at(spec: Schedulable, step: int, total_steps: int) -> int:
    """`value_at` rounded to an integer (resolutions, sample counts)."""
    return int(round(value_at(spec, step, total_steps)))
