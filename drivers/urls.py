"""Which driver a ``driver.endpoint`` picks, in pyserial's spirit: one URL names the board.

========================  ==========================================================
``spawn://``              :class:`~drivers.emulator.EmulatorDriver`, starting a rigsim process
``inproc://``             :class:`~drivers.emulator.EmulatorDriver`, the emulator in this process
``tcp://HOST:PORT``,      :class:`~drivers.emulator.EmulatorDriver`, a running ``rigsim serve``
``ipc://PATH``
a device path or a        :class:`~drivers.serial_daq.SerialDAQDriver` (``/dev/ttyACM0``, ``COM3``,
pyserial URL              ``socket://``, ``rfc2217://``, ``loop://``, ...)
========================  ==========================================================

The grammar itself (and its error message) is :func:`hil.config.experiment_config.endpoint_kind`,
so a bad URL is refused when the config is loaded, naming ``driver.endpoint``.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Mapping

from drivers.base import Driver
from drivers.emulator import EmulatorDriver
from drivers.serial_daq import SerialDAQDriver
from hil.config.experiment_config import DriverSection, ExperimentConfig

__all__ = ["make_driver", "driver_for"]


def make_driver(section: DriverSection, *, rig_path: str | Path, rig_overrides: Mapping[str, Any],
                seed: int = 0, truth: bool = True, board_priority: int | None = None,
                board_cpus: tuple[int, ...] | None = None) -> Driver:
    """A new, unopened driver for ``section.endpoint``.

    ``rig_path``, ``rig_overrides`` and ``seed`` configure an emulated board (ignored by the
    serial driver: a real board is what it is); ``truth`` asks the emulator for the plant's true
    state with every sample; ``board_priority`` is the SCHED_FIFO priority of a spawned
    emulator's sample clock in real time, ``board_cpus`` the CPUs it may run on.
    """
    if section.kind == "serial":
        return SerialDAQDriver(section.endpoint, baud=section.baud, mode=section.mode,
                               timeout_s=section.timeout_s, error_budget=section.error_budget)
    return EmulatorDriver(rig_path, overrides=rig_overrides, endpoint=section.endpoint, mode=section.mode,
                          seed=seed, timeout_s=section.timeout_s, truth=truth, priority=board_priority,
                          keys=section.keys, key_name=section.key_name, cpus=board_cpus)


def driver_for(cfg: ExperimentConfig) -> Driver:
    """A new, unopened driver for an experiment's ``driver.endpoint``. A spawned emulator's sample
    clock runs one SCHED_FIFO priority above the loop's when the loop asks for one, and, when the
    loop is pinned (``loop.timing.cpu_affinity``), on the CPUs it is not pinned to, or on the
    loop's own with ``loop.timing.emulator_cpus: loop``."""
    timing = cfg.loop.timing
    fifo = timing.sched_fifo_priority
    return make_driver(cfg.driver, rig_path=cfg.rig_path(), rig_overrides=cfg.rig_overrides(), seed=cfg.seed,
                       truth=cfg.log.truth, board_priority=None if fifo is None else min(fifo + 1, 99),
                       board_cpus=_emulator_cpus(timing))


def _emulator_cpus(timing) -> tuple[int, ...] | None:
    """Where a spawned emulator runs: the loop's CPUs (``emulator_cpus: loop``) or the others,
    when the loop is pinned; None (not pinned) otherwise."""
    if timing.cpu_affinity and timing.emulator_cpus == "loop":
        return tuple(timing.cpu_affinity)
    return _other_cpus(timing.cpu_affinity)


def _other_cpus(loop_cpus) -> tuple[int, ...] | None:
    """The CPUs this process may use that the loop is not pinned to (None: no pinning asked, or
    none left over, when the emulator shares them)."""
    if not loop_cpus or not hasattr(os, "sched_getaffinity"):
        return None
    rest = sorted(os.sched_getaffinity(0) - set(loop_cpus))
    return tuple(rest) or None
