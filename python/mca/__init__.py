"""Motion cueing for driving simulators by model predictive control, from Python.

``run`` is ``mca run``: the supervised controller in closed loop on a scenario, returning the
summary (a dict, the CLI's ``summary.json``) and the trace (the CLI's ``trace.csv`` columns as
NumPy arrays, or a pandas DataFrame when pandas is installed and ``frame=True``). ``Controller``
steps the supervised controller in a loop of your own. ``compare`` runs strategies on scenarios.
``sweep`` runs a list of cases (dicts of ``run``'s arguments) one after another, or as tasks of a
Dask distributed client (a ``LocalCluster`` on one machine, dask-jobqueue's ``SlurmCluster`` or
``PBSCluster`` on many: see ``examples/sweep.py``).
Every error is ``McaError`` with the CLI's message. ``config`` is a dict of sections
(``{"nmpc": {"horizon": 40}}``), a TOML string, or None for the defaults.
"""

import csv
import functools
import io
import json

from ._mca import Controller as _Controller
from ._mca import McaError
from ._mca import Model as _Model
from ._mca import reference as _reference
from ._mca import run as _run

__all__ = ["McaError", "Controller", "run", "compare", "sweep", "model_step", "reference", "to_toml"]


def _value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_value(x)}" for k, x in v.items()) + " }"
    raise McaError(f"config value {v!r}: not a number, flag, string, list or table")


def to_toml(config):
    """The TOML text of a configuration dict of sections (a string passes through)."""
    if config is None:
        return ""
    if isinstance(config, str):
        return config
    lines = []
    for section, keys in config.items():
        if not isinstance(keys, dict):
            raise McaError(f"config section {section!r}: not a table of keys")
        lines.append(f"[{section}]")
        lines.extend(f"{k} = {_value(v)}" for k, v in keys.items())
    return "\n".join(lines) + "\n"


def _trace(text, frame):
    rows = list(csv.reader(io.StringIO(text)))
    header, body = rows[0], rows[1:]
    columns = {}
    for i, name in enumerate(header):
        values = [r[i] for r in body]
        try:
            columns[name] = [float(v) if v != "" else float("nan") for v in values]
        except ValueError:
            columns[name] = values
    try:
        import numpy as np

        columns = {k: (np.array(v) if v and isinstance(v[0], float) else np.array(v, dtype=object)) for k, v in columns.items()}
    except ImportError:
        pass
    if frame:
        import pandas as pd

        return pd.DataFrame(columns)
    return columns


def run(scenario="multi-event", controller="nmpc", mode=None, strategy=None, qp=None, table=None,
        config=None, duration=None, frame=False):
    """``mca run``: returns ``(summary, trace)``."""
    summary, trace = _run(scenario, controller, mode, strategy, qp, table, to_toml(config), duration)
    return json.loads(summary), _trace(trace, frame)


def compare(scenarios=("multi-event",), strategies=("cold", "hold-first", "shift"), controller="nmpc",
            mode="sqp", qp=None, table=None, config=None, duration=None):
    """Every strategy on every scenario: a list of summaries (the rows of ``mca compare``)."""
    return [run(s, controller, mode, st, qp, table, config, duration)[0] for s in scenarios for st in strategies]


def _summary(case):
    """One case of a sweep: ``run(**case)``'s summary (the trace stays on the worker)."""
    return run(**case)[0]


def sweep(cases, client=None):
    """Runs every case (a dict of ``run``'s keyword arguments: ``scenario``, ``controller``,
    ``mode``, ``strategy``, ``qp``, ``table``, ``config``, ``duration``) and returns their
    summaries in the cases' order.

    Without ``client``, one after another in this process. With a Dask distributed ``Client``,
    one task per case on its workers (each a process of its own: give them one thread each, as
    ``LocalCluster(n_workers=N, threads_per_worker=1)`` or a jobqueue cluster with
    ``processes=cores``); the figures are those of the serial loop, but for the step times, which
    are each worker's. Every worker must have this package installed, and the files a case names
    (drive logs, tables) at the same path. A case that fails raises its ``McaError`` here.
    """
    cases = [dict(c) for c in cases]
    for i, c in enumerate(cases):
        unknown = set(c) - {"scenario", "controller", "mode", "strategy", "qp", "table", "config", "duration"}
        if unknown:
            raise McaError(f"sweep case {i}: unknown argument(s) {sorted(unknown)} (those of mca.run)")
    if client is None:
        return [_summary(c) for c in cases]
    # pure=False: a case given twice runs twice (its step times are measured again)
    futures = client.map(_summary, cases, pure=False)
    return client.gather(futures)


def reference(scenario="multi-event", config=None, duration=None):
    """A scenario's reference: a list of samples at the configuration's step, ``[long, lat]``
    (m/s^2) in 4-DoF and ``[long, lat, vert, yaw_rate]`` (m/s^2, rad/s) in 6-DoF."""
    return _reference(scenario, to_toml(config), duration)


@functools.lru_cache(maxsize=16)
def _model(toml):
    return _Model(toml)


def model_step(x, u, config=None):
    """The configuration's model one step on: ``(x_next, f)`` (``f``: what the driver feels at
    x, ``[f_long, f_lat, f_vert - g, omega_yaw]``; x of 12 values, the 4-DoF layout with heave
    and yaw at 0, or of 18; x_next as long as x).
    The model is discretised once per configuration (the last 16 are kept)."""
    return _model(to_toml(config)).step([float(v) for v in x], [float(v) for v in u])


class Controller:
    """A supervised controller: ``step(x, reference) -> (u, report)``, ``reset()``."""

    def __init__(self, controller="nmpc", mode=None, strategy=None, qp=None, table=None, config=None):
        self._c = _Controller(controller, mode, strategy, qp, table, to_toml(config))

    @property
    def window(self):
        """The most reference samples a step takes (the horizon + 1)."""
        return self._c.window

    def step(self, x, reference):
        """The command sent (6 values; heave and yaw 0 in 4-DoF) and the report (a dict) for
        state x (12 or 18 values) and the reference from now on (samples ``[long, lat]`` or
        ``[long, lat, vert, yaw_rate]``)."""
        return self._c.step([float(v) for v in x], [[float(v) for v in r] for r in reference])

    def reset(self):
        self._c.reset()
