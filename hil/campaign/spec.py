"""Campaign files: a base experiment, a matrix of named conditions, seeds; expanded into runs.

A campaign file (YAML, see docs/campaigns.md) names a base experiment config, common ``set``
overrides, the conditions (each a name, optionally its own base config, its own ``set``
overrides and the thesis row it reproduces), the noise seeds, an optional duration for short
runs and the driver endpoint. ``set`` maps dotted key paths to values exactly like ``hil run --set
key.path=value`` (the value here is already YAML). ``products`` generate conditions as the
cross product of named levels of a few axes.

:func:`load_campaign` validates the file (key-path errors), expands the conditions, builds and
validates every condition's experiment config (so a bad override is refused before anything
runs, with the key path of the override in the campaign file), checks each condition against
the thesis row it claims, and returns a :class:`Campaign`. :meth:`Campaign.runs` lists the
(condition, seed) runs as picklable :class:`RunSpec`\\ s, which :func:`resolve_run_config`
turns into an :class:`~hil.config.experiment_config.ExperimentConfig` (in a worker process).

Overrides apply in this order, later ones winning: the base file; the campaign's ``endpoint``;
the campaign's ``set``; the product's ``set`` and its levels' overrides, or the condition's
``set``; command-line ``--socket``; the duration (``duration_s`` of the file, then
``--duration``); the seed and the run name (the condition's name), which the campaign owns.
"""

from __future__ import annotations

import fnmatch
import itertools
import os
import re
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Annotated, Any, Literal, Sequence

from pydantic import AfterValidator, Field, field_validator, model_validator

from hil.campaign.execution import EMULATOR_ENDPOINTS
from hil.campaign.thesis_values import ThesisValue, ThesisValues, load_thesis_values
from hil.config.experiment_config import ExperimentConfig, anchor_paths, resolve_config
from hil.runtime.assembly import check_config
from hil.errors import ConfigError
from hil.results.labels import controller_label
from hil.config.validation import Strict, load_yaml, set_path, validate

__all__ = [
    "CampaignFile",
    "ConditionSpec",
    "ProductSpec",
    "Override",
    "Condition",
    "Campaign",
    "RunSpec",
    "load_campaign",
    "resolve_run_config",
    "select_seeds",
    "DEFAULT_SEEDS",
]

#: the thesis repeated every rig test five times
DEFAULT_SEEDS = 5

_NAME = r"^[A-Za-z0-9][A-Za-z0-9._+-]*$"
_NAME_RE = re.compile(_NAME)
#: keys the campaign sets itself for every run
_OWNED_KEYS = {"seed": "the seeds come from the campaign's `seeds`",
               "name": "each run is named after its condition"}

def _check_overrides(v: dict) -> dict:
    for key in v:
        if not isinstance(key, str) or not key or any(not part for part in key.split(".")):
            raise ValueError(f"keys are dotted key paths like rig.load_mass, got {key!r}")
        if key in _OWNED_KEYS:
            raise ValueError(f"{key!r} cannot be overridden here: {_OWNED_KEYS[key]}")
    return v


#: dotted key path -> value, as ``hil run --set`` takes them
Overrides = Annotated[dict[str, Any], AfterValidator(_check_overrides)]


class ConditionSpec(Strict):
    """One named condition: its overrides of the base config and the thesis row it reproduces."""

    name: str = Field(..., pattern=_NAME, description="condition name (a run directory name)")
    description: str = ""
    base: str | None = Field(None, description="experiment config of this condition; default: the campaign's base")
    set: Overrides = Field(default_factory=dict, description="dotted key path -> value, like hil run --set")
    thesis: str | None = Field(None, description="id of the thesis row this condition reproduces")


class ProductSpec(Strict):
    """Conditions as the cross product of the levels of named axes.

    ``axes`` maps an axis name to its levels, each a level name → overrides; the generated
    condition ``<name>-<level>-<level>...`` (levels in axis order) applies ``set`` then each
    level's overrides.
    """

    name: str = Field(..., pattern=_NAME, description="prefix of the generated condition names")
    description: str = ""
    base: str | None = None
    set: Overrides = Field(default_factory=dict)
    axes: dict[str, dict[str, Overrides]] = Field(..., min_length=1)
    thesis: dict[str, str] = Field(default_factory=dict, description="generated condition name -> thesis row id")

    @field_validator("axes")
    @classmethod
    def _axes(cls, v: dict) -> dict:
        for axis, levels in v.items():
            if not levels:
                raise ValueError(f"axis {axis!r} has no levels")
            for level in levels:
                if not _NAME_RE.match(level):
                    raise ValueError(f"level name {level!r} of axis {axis!r} must match {_NAME}")
        return v


class CampaignFile(Strict):
    """The top level of a campaign file."""

    name: str = Field(..., pattern=_NAME, description="campaign name (the default output directory)")
    description: str = ""
    base: str | None = Field(None, description="experiment config every condition starts from "
                                               "(relative to the campaign file)")
    set: Overrides = Field(default_factory=dict, description="overrides common to every condition")
    seeds: int | list[int] = Field(DEFAULT_SEEDS, description="a count N (seeds 1..N) or the list of seeds")
    duration_s: float | None = Field(None, gt=0, description="run length for every condition (s); "
                                                             "default: each config's loop.duration_s")
    endpoint: Literal["inproc://", "spawn://"] = Field(
        "inproc://", description="driver.endpoint of every run: the emulator in process (inproc://) or a rigsim "
                                 "process per run over its socket (spawn://)")
    thesis_values: str | None = Field(None, description="thesis values file (relative to the campaign file)")
    scheduler: str | None = Field(None, description="address of a running Dask scheduler (tcp://HOST:8786) to run "
                                                    "on; default: a local cluster (--scheduler and "
                                                    "DASK_SCHEDULER_ADDRESS also set it)")
    conditions: list[ConditionSpec] = Field(default_factory=list)
    products: list[ProductSpec] = Field(default_factory=list)

    @field_validator("seeds")
    @classmethod
    def _seeds(cls, v):
        if isinstance(v, int):
            if v < 1:
                raise ValueError(f"must be >= 1, got {v}")
        else:
            if not v:
                raise ValueError("the list of seeds is empty")
            if any(s < 0 for s in v):
                raise ValueError(f"seeds must be >= 0, got {v}")
            if len(set(v)) != len(v):
                raise ValueError(f"seeds repeat, got {v}")
        return v

    @model_validator(mode="after")
    def _has_conditions(self) -> "CampaignFile":
        if not self.conditions and not self.products:
            raise ValueError("a campaign needs at least one entry in conditions or products")
        return self


@dataclass(frozen=True)
class Override:
    """One ``key = value`` applied to a config, and where it was written (a campaign key path)."""

    key: str
    value: Any
    origin: str


@dataclass(frozen=True)
class Condition:
    """An expanded, validated condition and what it runs (resolved from its config, SI units)."""

    name: str
    origin: str                        # key path in the campaign file ("conditions.3")
    base: Path
    overrides: tuple[Override, ...]    # in application order; seed and name not included
    description: str
    actuator: str
    controller: str
    valves: str
    reference: str
    load_mass: float                   # kg on the rig
    model_load_mass: float             # kg the controller's model assumes
    frequency_hz: float | None         # sine only
    duration_s: float
    thesis: ThesisValue | None = None
    label: str = ""                    # the law and its estimators (hil.results.labels.controller_label)

    def describe(self) -> dict:
        """The condition's descriptive columns (results tables)."""
        return {"condition": self.name, "actuator": self.actuator, "controller": self.controller,
                "label": self.label or self.controller,
                "valves": self.valves, "reference": self.reference, "load_mass": self.load_mass,
                "model_load_mass": self.model_load_mass, "frequency_hz": self.frequency_hz}


@dataclass(frozen=True)
class RunSpec:
    """One (condition, seed) run, picklable for a worker process."""

    index: int
    condition: str
    seed: int
    base: str
    overrides: tuple[tuple[str, Any], ...]
    run_dir: str
    plot: bool = False


@dataclass(frozen=True)
class Campaign:
    """A loaded campaign: its conditions and seeds, ready to run."""

    name: str
    description: str
    source: Path
    actuator: str
    seeds: tuple[int, ...]
    endpoint: str
    duration_s: float | None
    thesis_values: Path | None
    conditions: tuple[Condition, ...]
    file_data: dict = field(default_factory=dict, repr=False)
    scheduler: str | None = None

    def runs(self, out_dir: str | Path, *, plot: bool = False) -> list[RunSpec]:
        """Every (condition, seed), condition-major, with its run directory
        ``out_dir/runs/<condition>/seed-<seed>``."""
        out = Path(out_dir)
        specs = []
        for cond in self.conditions:
            for seed in self.seeds:
                pairs = tuple((o.key, o.value) for o in cond.overrides) + (("seed", seed), ("name", cond.name))
                specs.append(RunSpec(index=len(specs), condition=cond.name, seed=seed, base=str(cond.base),
                                     overrides=pairs, run_dir=str(out / "runs" / cond.name / f"seed-{seed}"),
                                     plot=plot))
        return specs


def resolve_run_config(base: str | Path, overrides: Sequence[tuple[str, Any]]) -> ExperimentConfig:
    """The experiment config of ``base`` with ``overrides`` (dotted key, value) applied in order,
    validated against the schema (a value of None sets the key to null); the run's assembly
    checks the rest."""
    data = anchor_paths(load_yaml(base), Path(base).absolute().parent)
    for key, value in overrides:
        set_path(data, key, value)
    return resolve_config(data, source=str(base))


def select_seeds(seeds: int | Sequence[int], n: int | None = None) -> tuple[int, ...]:
    """The campaign's seeds (a count N means 1..N); with ``n``, the first n of them, extended by
    consecutive seeds after the largest when n is larger."""
    base = tuple(range(1, seeds + 1)) if isinstance(seeds, int) else tuple(seeds)
    if n is None:
        return base
    if n < 1:
        raise ConfigError(f"must be >= 1, got {n}", path="--seeds")
    if n <= len(base):
        return base[:n]
    top = max(base)
    return base + tuple(range(top + 1, top + 1 + n - len(base)))


@dataclass
class _Draft:
    name: str
    origin: str
    base: str | None
    base_origin: str
    overrides: list[Override]
    description: str
    thesis: str | None
    thesis_origin: str


def _expand(spec: CampaignFile) -> list[_Draft]:
    drafts: list[_Draft] = []
    for i, c in enumerate(spec.conditions):
        origin = f"conditions.{i}"
        drafts.append(_Draft(c.name, origin, c.base, f"{origin}.base" if c.base else "base",
                             [Override(k, v, f"{origin}.set.{k}") for k, v in c.set.items()],
                             c.description, c.thesis, f"{origin}.thesis"))
    for i, p in enumerate(spec.products):
        origin = f"products.{i}"
        axes = list(p.axes.items())
        generated = []
        for levels in itertools.product(*(list(lv.items()) for _, lv in axes)):
            name = "-".join([p.name] + [lv for lv, _ in levels])
            overrides = [Override(k, v, f"{origin}.set.{k}") for k, v in p.set.items()]
            for (axis, _), (level, level_set) in zip(axes, levels):
                overrides += [Override(k, v, f"{origin}.axes.{axis}.{level}.{k}") for k, v in level_set.items()]
            generated.append(name)
            drafts.append(_Draft(name, origin, p.base, f"{origin}.base" if p.base else "base", overrides,
                                 p.description, p.thesis.get(name), f"{origin}.thesis.{name}"))
        for name in p.thesis:
            if name not in generated:
                raise ConfigError(f"no generated condition of this name; generated: {', '.join(generated)}",
                                  path=f"{origin}.thesis.{name}")
    seen: dict[str, str] = {}
    for d in drafts:
        if d.name in seen:
            raise ConfigError(f"condition name {d.name!r} is used twice (also at {seen[d.name]})",
                              path=f"{d.origin}.name" if d.origin.startswith("conditions") else d.origin)
        seen[d.name] = d.origin
    return drafts


def _culprit(exc: ConfigError, overrides: Sequence[Override]) -> str | None:
    """The campaign key path of the override that set the failing key, if one did."""
    if not exc.path:
        return None
    for o in reversed(overrides):
        if exc.path == o.key or exc.path.startswith(o.key + "."):
            return o.origin
    return None


def _with_source(exc: ConfigError, source: str) -> ConfigError:
    """``exc`` again, naming the file it is about."""
    text = str(exc)
    prefix = f"{exc.path}: " if exc.path else ""
    return ConfigError(text[len(prefix):] if text.startswith(prefix) else text, path=exc.path, source=source)


def _resolve_path(raw: str, campaign_dir: Path) -> Path:
    p = Path(raw).expanduser()
    return p if p.is_absolute() else Path(os.path.normpath(campaign_dir / p))


def load_campaign(path: str | Path, *, duration_s: float | None = None, seeds: int | None = None,
                  endpoint: str | None = None, only: Sequence[str] = ()) -> Campaign:
    """Read, expand and validate a campaign file.

    ``duration_s``, ``seeds`` (a count: the first N of the file's seeds), ``endpoint``
    (``"inproc://"`` or ``"spawn://"``) and ``only`` (fnmatch patterns of condition names to keep) are
    the command line's overrides. Raises ConfigError naming the campaign key path.
    """
    source = Path(path)
    data = load_yaml(source)
    spec = validate(CampaignFile, data, source=str(source))
    where = source.parent
    if duration_s is not None and not duration_s > 0:
        raise ConfigError(f"must be > 0 s, got {duration_s}", path="--duration", source=str(source))
    try:
        seed_list = select_seeds(spec.seeds, seeds)
        drafts = _expand(spec)
        if only:
            kept = [d for d in drafts if any(fnmatch.fnmatchcase(d.name, pat) for pat in only)]
            if not kept:
                raise ConfigError(f"{', '.join(only)} matched no condition; conditions: "
                                  f"{', '.join(d.name for d in drafts)}", path="--only")
            drafts = kept
        thesis_path = _resolve_path(spec.thesis_values, where) if spec.thesis_values else None
        thesis: ThesisValues | None = None
        if thesis_path is not None:
            if not thesis_path.is_file():
                raise ConfigError(f"no such file: {thesis_path}", path="thesis_values")
            thesis = load_thesis_values(thesis_path)
        head: list[Override] = []
        tail: list[Override] = []
        if endpoint is None:
            head.append(Override("driver.endpoint", spec.endpoint, "endpoint"))
        else:
            tail.append(Override("driver.endpoint", endpoint, "--socket" if endpoint == "spawn://" else "endpoint"))
        if spec.duration_s is not None:
            tail.append(Override("loop.duration_s", spec.duration_s, "duration_s"))
        if duration_s is not None:
            tail.append(Override("loop.duration_s", float(duration_s), "--duration"))
        common = [Override(k, v, f"set.{k}") for k, v in spec.set.items()]
        conditions = []
        actuator = None
        for d in drafts:
            cond = _build_condition(d, spec, where, head + common + d.overrides + tail, seed_list[0], thesis)
            if actuator is None:
                actuator = cond.actuator
            elif cond.actuator != actuator:
                raise ConfigError(f"condition {d.name!r} runs the {cond.actuator}, the campaign's first "
                                  f"condition the {actuator}; a campaign is about one actuator", path=d.origin)
            conditions.append(cond)
    except ConfigError as exc:
        if exc.source:
            raise
        raise _with_source(exc, str(source)) from None
    return Campaign(name=spec.name, description=spec.description, source=source, actuator=actuator,
                    seeds=seed_list, endpoint=endpoint or spec.endpoint,
                    duration_s=duration_s if duration_s is not None else spec.duration_s,
                    thesis_values=thesis_path, conditions=tuple(conditions), file_data=data,
                    scheduler=spec.scheduler)


def _build_condition(d: _Draft, spec: CampaignFile, where: Path, overrides: list[Override], seed: int,
                     thesis: ThesisValues | None) -> Condition:
    raw_base = d.base or spec.base
    if raw_base is None:
        raise ConfigError("no base config: give `base` at the top of the campaign or in the condition",
                          path=f"{d.origin}.base")
    base = _resolve_path(raw_base, where)
    if not base.is_file():
        raise ConfigError(f"no such file: {base}", path=d.base_origin)
    try:
        cfg = resolve_run_config(base, [(o.key, o.value) for o in overrides] + [("seed", seed), ("name", d.name)])
        rig = check_config(cfg).rig
    except ConfigError as exc:
        culprit = _culprit(exc, overrides) or d.origin
        raise ConfigError(f"condition {d.name!r}: {exc}", path=culprit) from None
    if cfg.driver.endpoint not in EMULATOR_ENDPOINTS:
        culprit = next((o.origin for o in reversed(overrides) if o.key == "driver.endpoint"), d.origin)
        raise ConfigError(f"condition {d.name!r}: a campaign runs on the emulator only "
                          f"({' or '.join(EMULATOR_ENDPOINTS)}), got driver.endpoint {cfg.driver.endpoint!r}",
                          path=culprit)
    model_load = cfg.controller.model.load_mass
    cond = Condition(
        name=d.name, origin=d.origin, base=base, overrides=tuple(overrides), description=d.description,
        actuator=cfg.rig.actuator, controller=cfg.controller.kind, valves=rig.valves,
        reference=cfg.reference.kind, load_mass=float(rig.load_mass),
        model_load_mass=float(model_load if model_load is not None else rig.load_mass),
        frequency_hz=cfg.reference.frequency_hz if cfg.reference.kind == "sine" else None,
        duration_s=cfg.loop.duration_s, label=controller_label(cfg.model_dump()),
    )
    if d.thesis is None:
        return cond
    if thesis is None:
        raise ConfigError("the campaign names no thesis_values file", path=d.thesis_origin)
    try:
        row = thesis.row(cond.actuator, d.thesis)
    except ConfigError as exc:
        raise ConfigError(str(exc), path=d.thesis_origin) from None
    wrong = row.mismatches(controller=cond.controller, valves=cond.valves, reference=cond.reference,
                           load_mass=cond.load_mass, model_load_mass=cond.model_load_mass,
                           frequency_hz=cond.frequency_hz)
    if wrong:
        raise ConfigError(f"condition {d.name!r} does not run thesis row {d.thesis!r}: " + "; ".join(wrong),
                          path=d.thesis_origin)
    return replace(cond, thesis=thesis.value(cond.actuator, d.thesis))
