"""Tuning spaces: which config keys ``hil tune`` varies, on what runs it scores them, and how.

A space file (YAML, see docs/tuning.md) names

- ``parameters``: dotted config key paths with a range (``low``, ``high``, optionally ``log``
  and ``integer``) or a ``choices`` list;
- ``conditions``: the runs each trial is scored on, as campaign conditions (a name and ``set``
  overrides of the starting config), each run with every one of ``seeds``, ``duration_s`` long;
- ``objective``: the mean of ``metric`` (a ``summary.json`` metric, default ``rmse``) over
  conditions x seeds, subject to the mean ``saturated_fraction`` staying at or below
  ``saturated_fraction_max`` (an Optuna constraint);
- ``sampler``: the TPE sampler's seed and its number of random start-up trials;
- ``validation``: held-out conditions and seeds (other frequencies, loads, seeds than the tuned
  ones) on which the tuned config is compared with the starting one at the end.

:func:`load_space` validates the file (unknown keys refused, key paths named) and checks every
parameter against the starting config: its key must exist in the config schema and both ends
of its range must give a valid config.
"""

from __future__ import annotations

import copy
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pydantic import Field, model_validator

from hil.campaign.spec import Overrides
from hil.config.experiment_config import ExperimentConfig, resolve_config
from hil.config.validation import Strict, load_yaml, set_path, validate
from hil.errors import ConfigError

__all__ = ["ParameterSpec", "distribution", "TuningCondition", "ObjectiveSpec", "SamplerSpec", "ValidationSpec", "TuningSpace",
           "Space", "load_space", "configure", "METRICS"]

#: summary.json metrics a study may minimise
METRICS = ("rmse", "max_abs_error", "u_rms", "rmse_true", "sse")

_NAME = r"^[A-Za-z0-9][A-Za-z0-9._+-]*$"


class ParameterSpec(Strict):
    """One tuned key: a range (``low``..``high``, on a log scale with ``log``, whole numbers with
    ``integer``) or a list of ``choices``."""

    low: float | None = None
    high: float | None = None
    log: bool = False
    integer: bool = False
    choices: list[Any] | None = Field(None, min_length=1)

    @model_validator(mode="after")
    def _range_or_choices(self) -> "ParameterSpec":
        if self.choices is not None:
            if self.low is not None or self.high is not None or self.log or self.integer:
                raise ValueError("give either choices or low/high (with log, integer), not both")
            return self
        if self.low is None or self.high is None:
            raise ValueError("give low and high (or a choices list)")
        if not self.low < self.high:
            raise ValueError(f"low must be below high, got {self.low} and {self.high}")
        if self.log and self.low <= 0:
            raise ValueError(f"a log range needs low > 0, got {self.low}")
        if self.integer and (self.low != int(self.low) or self.high != int(self.high)):
            raise ValueError(f"an integer range needs whole-number ends, got {self.low} and {self.high}")
        return self

    def ends(self) -> list[Any]:
        """The values that bound the range (the choices of a list)."""
        if self.choices is not None:
            return list(self.choices)
        if self.integer:
            return [int(self.low), int(self.high)]
        return [self.low, self.high]


def distribution(p: ParameterSpec):
    """The Optuna distribution of a parameter (a tuning space's or a calibration file's)."""
    from optuna.distributions import CategoricalDistribution, FloatDistribution, IntDistribution

    if p.choices is not None:
        return CategoricalDistribution(p.choices)
    if p.integer:
        return IntDistribution(int(p.low), int(p.high), log=p.log)
    return FloatDistribution(p.low, p.high, log=p.log)


class TuningCondition(Strict):
    """A condition a trial is scored on: overrides of the starting config."""

    name: str = Field(..., pattern=_NAME)
    description: str = ""
    set: Overrides = Field(default_factory=dict, description="dotted key path -> value, like hil run --set")


class ObjectiveSpec(Strict):
    metric: str = Field("rmse", description=f"summary.json metric to minimise: {', '.join(METRICS)}")
    saturated_fraction_max: float = Field(0.05, ge=0, le=1, description="largest mean share of ticks at the "
                                                                         "command limit (a constraint)")

    @model_validator(mode="after")
    def _metric(self) -> "ObjectiveSpec":
        if self.metric not in METRICS:
            raise ValueError(f"metric must be one of {', '.join(METRICS)}, got {self.metric!r}")
        return self


class SamplerSpec(Strict):
    seed: int = Field(1, ge=0, description="seed of the TPE sampler: same seed and trials, same study")
    startup_trials: int = Field(10, ge=1, description="random trials before TPE models the results")


class ValidationSpec(Strict):
    seeds: int | list[int] = Field(3, description="a count N (seeds 101..100+N) or the list of noise seeds")
    conditions: list[TuningCondition] = Field(..., min_length=1)


class TuningSpace(Strict):
    """The top level of a space file."""

    name: str = Field(..., pattern=_NAME)
    description: str = ""
    parameters: dict[str, ParameterSpec] = Field(..., min_length=1)
    conditions: list[TuningCondition] = Field(..., min_length=1)
    seeds: int | list[int] = Field(1, description="a count N (seeds 1..N) or the list of noise seeds")
    duration_s: float | None = Field(None, gt=0, description="run length (s); default: the config's")
    objective: ObjectiveSpec = Field(default_factory=ObjectiveSpec)
    sampler: SamplerSpec = Field(default_factory=SamplerSpec)
    validation: ValidationSpec


@dataclass(frozen=True)
class Space:
    """A loaded space: the file's contents with the seeds expanded and the paths resolved."""

    spec: TuningSpace
    source: Path
    seeds: tuple[int, ...]
    validation_seeds: tuple[int, ...]

    @property
    def name(self) -> str:
        return self.spec.name

    def run_overrides(self, condition: TuningCondition, seed: int) -> list[tuple[str, Any]]:
        """What the study sets on the starting config for one run (after the trial's values)."""
        pairs = list(condition.set.items())
        pairs.append(("driver.endpoint", "inproc://"))
        if self.spec.duration_s is not None:
            pairs.append(("loop.duration_s", self.spec.duration_s))
        return pairs + [("seed", seed), ("name", condition.name)]


def _seeds(value: int | list[int], first: int, path: str) -> tuple[int, ...]:
    if isinstance(value, int):
        if value < 1:
            raise ConfigError(f"must be >= 1, got {value}", path=path)
        return tuple(range(first, first + value))
    if not value or len(set(value)) != len(value) or any(s < 0 for s in value):
        raise ConfigError(f"a list of distinct seeds >= 0, got {value}", path=path)
    return tuple(value)


def _check_exists(resolved: dict, key: str) -> None:
    """A tuned key must be a key of the (resolved) starting config: a typo is not a new gain."""
    node: Any = resolved
    for i, part in enumerate(key.split(".")):
        if not isinstance(node, dict) or part not in node:
            there = ", ".join(sorted(node)) if isinstance(node, dict) else "none (a value, not a section)"
            raise ConfigError(f"no key {part!r} in the starting config at {'.'.join(key.split('.')[:i]) or 'the top'}; "
                              f"keys there: {there}", path=f"parameters.{key}")
        node = node[part]


def configure(start: dict, params: dict[str, Any], overrides: list[tuple[str, Any]],
              source: str | None = None) -> ExperimentConfig:
    """The starting config (a YAML mapping) with a trial's values, then ``overrides``, schema-checked."""
    data = copy.deepcopy(start)
    for key, value in list(params.items()) + list(overrides):
        set_path(data, key, value)
    return resolve_config(data, source=source)


def load_space(path: str | Path, start: dict, start_source: str) -> Space:
    """Read and check a space file against the starting config ``start`` (its YAML mapping)."""
    source = Path(path)
    spec = validate(TuningSpace, load_yaml(source), source=str(source))
    try:
        seeds = _seeds(spec.seeds, 1, "seeds")
        held_out = _seeds(spec.validation.seeds, 101, "validation.seeds")
        for where, conds in (("conditions", spec.conditions), ("validation.conditions", spec.validation.conditions)):
            seen = set()
            for i, c in enumerate(conds):
                if c.name in seen:
                    raise ConfigError(f"condition name {c.name!r} is used twice", path=f"{where}.{i}.name")
                seen.add(c.name)
        overlap = set(seeds) & set(held_out)
        same = [c.name for c in spec.validation.conditions
                if any(c.set == t.set for t in spec.conditions)] if overlap else []
        if same:
            raise ConfigError(f"held-out condition(s) {', '.join(same)} repeat a tuned condition with tuned seeds "
                              f"{sorted(overlap)}: validation must use other conditions or other seeds",
                              path="validation")
        space = Space(spec, source, seeds, held_out)
        first = spec.conditions[0]
        resolved = json.loads(configure(start, {}, [], source=start_source).model_dump_json())
        for key, p in spec.parameters.items():
            _check_exists(resolved, key)
            for value in p.ends():
                try:
                    configure(start, {key: value}, space.run_overrides(first, seeds[0]), source=start_source)
                except ConfigError as exc:
                    raise ConfigError(f"{value!r} does not give a valid config: {exc}", path=f"parameters.{key}")
        for where, conds in (("conditions", spec.conditions), ("validation.conditions", spec.validation.conditions)):
            for i, c in enumerate(conds):
                try:
                    configure(start, {}, space.run_overrides(c, seeds[0]), source=start_source)
                except ConfigError as exc:
                    raise ConfigError(f"condition {c.name!r}: {exc}", path=f"{where}.{i}.set")
    except ConfigError as exc:
        if exc.source:
            raise
        raise ConfigError(exc.message, path=exc.path, source=str(source)) from None
    return space
