"""What a run runs, in words: the law and the estimators it is fed, from the resolved config.

One place decides the name of a controller set-up, so that a results row, a campaign condition,
a run figure's title and a comparison's legend all say the same thing (tables, plots and the
campaign aggregation call :func:`controller_label`):

- ``"DAB-SMC (thesis estimators)"``: the law as the thesis ran it, velocity and acceleration by
  20-point regressions (SMC, B-SMC and PID alike; PID reads no acceleration);
- ``"DAB-SMC + ESO"``: the motion observer (``controller.options.motion_observer_hz``, a
  third-order extended-state observer) is in the loop: its velocity replaces the regression's
  and its disturbance estimate corrects the force-balance acceleration;
- ``"DAB-SMC (force-balance acceleration)"``: the force balance without the observer;
- further notes in parentheses for anything else that differs from the thesis's chain
  (other regression windows, raw encoder counts, SMC's static friction estimate).
"""

from __future__ import annotations

from typing import Any, Mapping

__all__ = ["CONTROLLER_NAMES", "controller_name", "controller_label", "THESIS_WINDOW"]

#: display names of the built-in laws
CONTROLLER_NAMES = {"pid": "PID", "smc": "SMC", "bsmc": "B-SMC", "dabsmc": "DAB-SMC", "constant": "constant command",
                    "none": "open loop"}

#: the thesis's regression window (samples), for velocity and for acceleration
THESIS_WINDOW = 20

_MODEL_BASED = ("smc", "bsmc", "dabsmc")


def controller_name(kind: str) -> str:
    """Display name of ``controller.kind``: the thesis's abbreviation, or a user class's name."""
    if kind in CONTROLLER_NAMES:
        return CONTROLLER_NAMES[kind]
    return kind.rpartition(":")[2] or kind


def _get(data: Mapping[str, Any] | None, *keys: str, default: Any = None) -> Any:
    for key in keys:
        if not isinstance(data, Mapping) or key not in data:
            return default
        data = data[key]
    return data


def controller_label(config: Mapping[str, Any]) -> str:
    """The law and its estimators as one label (module docstring), from a resolved config as plain
    data (``config.yaml`` of a run, or ``ExperimentConfig.model_dump()``)."""
    kind = str(_get(config, "controller", "kind", default="?"))
    name = controller_name(kind)
    if kind not in _MODEL_BASED and kind != "pid":
        return name
    est = _get(config, "estimator", default={}) or {}
    n_v = int(_get(est, "velocity", "n", default=THESIS_WINDOW))
    notes: list[str] = []
    eso = False
    if kind == "pid":
        if n_v == THESIS_WINDOW:
            notes.append("thesis estimators")
        else:
            notes.append(f"{n_v}-point velocity")
    else:
        opts = _get(config, "controller", "options", default={}) or {}
        eso = opts.get("motion_observer_hz") is not None
        acc = _get(est, "acceleration", "kind", default="regression")
        n_a = int(_get(est, "acceleration", "n", default=THESIS_WINDOW))
        if eso:
            if acc == "regression":
                notes.append("regression acceleration")
        elif acc == "model":
            notes.append("force-balance acceleration")
            if n_v != THESIS_WINDOW:
                notes.append(f"{n_v}-point velocity")
        elif n_v == THESIS_WINDOW and n_a == THESIS_WINDOW:
            notes.append("thesis estimators")
        else:
            notes.append(f"{n_v}/{n_a}-point regressions")
        if kind == "smc" and opts.get("friction") == "static":
            notes.append("static friction estimate")
    if _get(est, "interpolate_encoder", default=True) is False:
        notes.append("raw encoder counts")
    return name + (" + ESO" if eso else "") + (f" ({', '.join(notes)})" if notes else "")
