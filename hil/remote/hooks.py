"""The loop hooks of a run's remote side: telemetry publisher and control server, from ``monitor``.

The runtime knows nothing of sockets: :func:`hil.runtime.experiment.run_experiment` takes a
``hooks_factory``, and ``hil run`` passes :func:`build_hooks`. Configured by the ``monitor``
section of an experiment (checked by :func:`hil.network.endpoints.check_monitor_config`)::

    monitor:
      telemetry: tcp://127.0.0.1:9872   # PUB; PlotJuggler's ZMQ subscriber default port
      control: tcp://127.0.0.1:9873     # REP; `hil ctl tcp://127.0.0.1:9873 status`
      foxglove: 8765                    # Foxglove WebSocket server, loopback only (foxglove-sdk)
      rate_hz: 100                      # telemetry rate (a whole decimation of the loop rate)
      keys: null                        # CURVE key directory, needed off loopback

**Threads.** The loop thread only ever sends on the telemetry socket (never blocking) and reads
a few flags of the control server. Everything else (ZeroMQ's I/O thread, the CURVE
authenticator, the control server) runs in helper threads demoted to ordinary scheduling
(:mod:`hil.network.threads`), so they never compete with the loop at its priority or on its CPU.
"""

from __future__ import annotations

from hil.network import curve
from hil.network.endpoints import check_monitor_config
from hil.network.sockets import RemoteContext
from hil.remote.control_server import ControlServer
from hil.remote.foxglove_server import FoxgloveServer
from hil.remote.live_parameters import LiveParameters
from hil.remote.telemetry import TelemetryPublisher

__all__ = ["build_hooks"]


def build_hooks(handle) -> list:
    """The telemetry, control and Foxglove hooks of a run, from ``handle.cfg.monitor`` (empty if
    all are off), with the run's :class:`LiveParameters` when something can change them.

    ``handle`` is the :class:`hil.runtime.experiment.RunHandle`. The returned objects are loop hooks
    (``hook(k, recorder)``) with a ``close()`` to call after the run. Sockets are bound here, so
    a busy port or a bad key directory is reported before the first tick, as a
    :class:`ConfigError` naming the key.
    """
    plan = check_monitor_config(handle.cfg)
    if not plan.enabled:
        return []
    server_keys = None
    if plan.telemetry_secure or plan.control_secure:
        server_keys = curve.load_server_keys(plan.keys, path="monitor.keys")
    remote = RemoteContext.open(server_keys)
    hooks: list = []
    try:
        publisher = None
        if plan.telemetry is not None:
            publisher = TelemetryPublisher(
                plan.telemetry.url, columns=handle.recorder.columns, decimation=plan.decimation,
                dt=handle.loop.dt, remote=remote, secure=plan.telemetry_secure, clock=handle.clock,
                loop=handle.loop, driver=handle.driver, config_path="monitor.telemetry",
                timestamp_frame=handle.cfg.monitor.timestamp_frame)
            hooks.append(publisher)
        live = None
        if plan.control is not None or plan.foxglove is not None:
            live = LiveParameters(handle.cfg, handle.loop, getattr(handle.recorder, "log", None))
            hooks.append(live)
        if plan.foxglove is not None:
            host, port = plan.foxglove
            fox = FoxgloveServer(host, port, columns=handle.recorder.columns, dt=handle.loop.dt,
                                 decimation=plan.decimation, clock=handle.clock, live=live,
                                 name=f"pneuhil {handle.cfg.name}")
            hooks.append(fox)
            log = getattr(handle.recorder, "log", None)
            if log is not None:
                log.add_event_listener(fox.event)  # /events: what the log gets, as it gets it
        if plan.control is not None:
            server = ControlServer(plan.control.url, handle=handle, remote=remote, secure=plan.control_secure,
                                   telemetry=publisher, config_path="monitor.control", live=live)
            server.start()
            hooks.append(server)
    except BaseException:
        for hook in hooks:
            hook.close()
        remote.close()
        raise
    return hooks
