"""Motion cueing for driving simulators by model predictive control, from Python.

``run`` is ``mca run``: the supervised controller in closed loop on a scenario, returning the
summary (a dict, the CLI's ``summary.json``) and the trace (the CLI's ``trace.csv`` columns as
NumPy arrays, or a pandas DataFrame when pandas is installed and ``frame=True``). ``Controller``
steps the supervised controller in a loop of your own. ``compare`` runs strategies on scenarios.
``sweep`` runs a list of cases (dicts of ``run``'s arguments) one after another, or as tasks of a
Dask distributed client (a ``LocalCluster`` on one machine, dask-jobqueue's ``SlurmCluster`` or
``PBSCluster`` on many: see ``examples/sweep.py``).
Every error is a ``McaError`` with the CLI's message, of one of its kinds: ``ConfigError`` (a
configuration refused, its key named), ``InputError`` (an argument: a state, a reference, a
scenario, a name), ``SolverError`` (a controller or a run that failed). ``config`` is a dict of
sections (``{"nmpc": {"horizon": 40}}``), a TOML string, or None for the defaults.

The distribution is ``mca-motion-cueing`` (``pip install mca-motion-cueing``, or the wheel CI
builds); the import name stays ``mca``, the project's and its CLI's name.
"""

from __future__ import annotations

import csv
import functools
import io
import json
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

from ._mca import INPUT_NAMES, OUTPUT_NAMES, STATE_NAMES
from ._mca import ConfigError, InputError, McaError, SolverError
from ._mca import Controller as _Controller
from ._mca import Model as _Model
from ._mca import __version__
from ._mca import effective_config as _effective_config
from ._mca import reference as _reference
from ._mca import run as _run

__all__ = [
    "__version__", "McaError", "ConfigError", "InputError", "SolverError", "Controller", "Summary",
    "Trace", "run", "compare", "sweep", "model_step", "reference", "to_toml", "effective_config",
    "STATE_NAMES", "INPUT_NAMES", "OUTPUT_NAMES", "REFERENCE_NAMES",
]

#: A configuration: a dict of sections, a TOML string, or None for the defaults.
ConfigLike = Union[None, str, Mapping[str, Mapping[str, Any]]]
#: The names of a reference sample's values, in order (the first two in 4-DoF).
REFERENCE_NAMES = ["f_long", "f_lat", "f_vert", "yaw_rate"]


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


def to_toml(config: ConfigLike) -> str:
    """The TOML text of a configuration.

    Parameters
    ----------
    config : dict of sections, str or None
        ``{"nmpc": {"horizon": 40}}``; a TOML string passes through; None is ``""`` (the
        defaults, those of ``config/paper.toml``).
    """
    if config is None:
        return ""
    if isinstance(config, str):
        return config
    lines = []
    for section, keys in config.items():
        if not isinstance(keys, dict):
            raise ConfigError(f"config section {section!r}: not a table of keys")
        lines.append(f"[{section}]")
        lines.extend(f"{k} = {_value(v)}" for k, v in keys.items())
    return "\n".join(lines) + "\n"


def effective_config(config: ConfigLike = None) -> str:
    """The effective configuration as TOML: every key, the defaults included (what ``mca config
    show`` prints). Raises ``ConfigError`` for a configuration refused."""
    return _effective_config(to_toml(config))


class Summary(dict):
    """A run's summary: the CLI's ``summary.json`` as a dict, with ``summary["config"]`` the
    effective configuration it ran (TOML)."""

    def __repr__(self) -> str:
        keys = ("scenario", "controller", "strategy", "mode", "steps", "rmse_long", "rmse_lat",
                "max_commanded_violation")
        inner = ", ".join(f"{k}={self[k]!r}" for k in keys if k in self)
        return f"Summary({inner}, ...{len(self)} keys)"


class Trace(dict):
    """A run's trace: the CLI's ``trace.csv`` columns by name (NumPy arrays where NumPy is
    installed)."""

    def __repr__(self) -> str:
        rows = len(next(iter(self.values()))) if self else 0
        cols = list(self)
        shown = ", ".join(cols[:6]) + (", ..." if len(cols) > 6 else "")
        return f"Trace({rows} rows, {len(cols)} columns: {shown})"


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
    return Trace(columns)


def run(scenario: str = "multi-event", controller: str = "nmpc", mode: Optional[str] = None,
        strategy: Optional[str] = None, qp: Optional[str] = None, table: Optional[str] = None,
        config: ConfigLike = None, duration: Optional[float] = None,
        frame: bool = False) -> Tuple[Summary, Any]:
    """``mca run``: the supervised controller in closed loop on a scenario.

    Parameters
    ----------
    scenario : str
        A scenario's name (``mca scenarios`` lists them: ``multi-event``, ``hockenheim``,
        ``bumps``, ...), ``track:PATH``, ``drive:PATH`` or ``csv:PATH``.
    controller : str
        ``"nmpc"``, ``"hybrid"`` (needs ``table``) or ``"washout"``.
    mode : str, optional
        ``"rti"`` or ``"sqp"`` (default: the configuration's ``nmpc.mode``).
    strategy : str, optional
        The warm start: ``"cold"``, ``"hold-first"``, ``"hybrid-first"``, ``"hybrid-all"``,
        ``"shift"`` (default ``shift``).
    qp : str, optional
        ``"auto"``, ``"ipm"`` or ``"active-set"`` (default: the configuration's).
    table : str, optional
        The explicit table's file (``mca table build``), for the hybrid controller.
    config : dict, str or None
        The configuration (see ``to_toml``).
    duration : float, optional
        Cap the scenario's duration, s.
    frame : bool
        Return the trace as a pandas DataFrame (pandas must be installed).

    Returns
    -------
    (Summary, Trace)
        The summary (``summary.json``, with the effective configuration under ``"config"``)
        and the trace (``trace.csv``'s columns).
    """
    toml = to_toml(config)
    summary, trace = _run(scenario, controller, mode, strategy, qp, table, toml, duration)
    s = Summary(json.loads(summary))
    s["config"] = _effective_config(toml)
    return s, _trace(trace, frame)


def compare(scenarios: Sequence[str] = ("multi-event",),
            strategies: Sequence[str] = ("cold", "hold-first", "shift"), controller: str = "nmpc",
            mode: str = "sqp", qp: Optional[str] = None, table: Optional[str] = None,
            config: ConfigLike = None, duration: Optional[float] = None) -> List[Summary]:
    """Every strategy on every scenario: a list of summaries (the rows of ``mca compare``),
    scenario by scenario, strategy by strategy.

    Parameters
    ----------
    scenarios, strategies : sequences of str
        What ``run`` takes as ``scenario`` and ``strategy``.
    controller, mode, qp, table, config, duration
        As ``run``'s.
    """
    return [run(s, controller, mode, st, qp, table, config, duration)[0] for s in scenarios for st in strategies]


def _summary(case):
    """One case of a sweep: ``run(**case)``'s summary (the trace stays on the worker)."""
    return run(**case)[0]


def sweep(cases: Sequence[Mapping[str, Any]], client: Any = None) -> List[Summary]:
    """Runs every case (a dict of ``run``'s keyword arguments: ``scenario``, ``controller``,
    ``mode``, ``strategy``, ``qp``, ``table``, ``config``, ``duration``) and returns their
    summaries in the cases' order.

    Without ``client``, one after another in this process. With a Dask distributed ``Client``,
    one task per case on its workers (each a process of its own: give them one thread each, as
    ``LocalCluster(n_workers=N, threads_per_worker=1)`` or a jobqueue cluster with
    ``processes=cores``); the figures are those of the serial loop, but for the step times, which
    are each worker's. Every worker must have this package installed, and the files a case names
    (drive logs, tables) at the same path. A case that fails raises its ``McaError`` here.

    Parameters
    ----------
    cases : sequence of dict
        Each ``run``'s keyword arguments (``frame`` excepted).
    client : dask.distributed.Client, optional
        Where to run them (default: here, one after another).
    """
    cases = [dict(c) for c in cases]
    for i, c in enumerate(cases):
        unknown = set(c) - {"scenario", "controller", "mode", "strategy", "qp", "table", "config", "duration"}
        if unknown:
            raise InputError(f"sweep case {i}: unknown argument(s) {sorted(unknown)} (those of mca.run)")
    if client is None:
        return [_summary(c) for c in cases]
    # pure=False: a case given twice runs twice (its step times are measured again)
    futures = client.map(_summary, cases, pure=False)
    return client.gather(futures)


def reference(scenario: str = "multi-event", config: ConfigLike = None,
              duration: Optional[float] = None) -> List[List[float]]:
    """A scenario's reference: a list of samples at the configuration's step, ``[long, lat]``
    (m/s^2) in 4-DoF and ``[long, lat, vert, yaw_rate]`` (m/s^2, rad/s) in 6-DoF
    (``REFERENCE_NAMES``).

    Parameters
    ----------
    scenario : str
        As ``run``'s.
    config : dict, str or None
        The configuration (its step and ``platform.dof``).
    duration : float, optional
        Cap the scenario's duration, s.
    """
    return _reference(scenario, to_toml(config), duration)


@functools.lru_cache(maxsize=16)
def _model(toml):
    return _Model(toml)


def _state(x) -> List[float]:
    """A state by position (12 or 18 values) or by name (a mapping of ``STATE_NAMES`` to
    values; those left out are 0)."""
    if isinstance(x, Mapping):
        unknown = set(x) - set(STATE_NAMES)
        if unknown:
            raise InputError(f"state names {sorted(unknown)}: not among mca.STATE_NAMES")
        n = 18 if any(STATE_NAMES.index(k) >= 12 for k in x) else 12
        return [float(x.get(name, 0.0)) for name in STATE_NAMES[:n]]
    return [float(v) for v in x]


def _sample(k, r) -> List[float]:
    """A reference sample by position or by name (``REFERENCE_NAMES``; vertical and yaw rate
    may be left out, as 0)."""
    if isinstance(r, Mapping):
        unknown = set(r) - set(REFERENCE_NAMES)
        if unknown:
            raise InputError(f"reference sample {k}: names {sorted(unknown)} not among mca.REFERENCE_NAMES")
        n = 4 if ("f_vert" in r or "yaw_rate" in r) else 2
        return [float(r.get(name, 0.0)) for name in REFERENCE_NAMES[:n]]
    return [float(v) for v in r]


def model_step(x, u: Sequence[float], config: ConfigLike = None) -> Tuple[List[float], List[float]]:
    """The configuration's model one step on.

    Parameters
    ----------
    x : sequence of float or dict
        The state: 12 values (the 4-DoF layout, heave and yaw at 0) or 18, or by name
        (``{"s_long": 0.1, ...}``, ``STATE_NAMES``).
    u : sequence of float
        The command: 4 or 6 values (``INPUT_NAMES``).
    config : dict, str or None
        The configuration.

    Returns
    -------
    (x_next, f)
        The next state (as long as x) and what the driver feels at x,
        ``[f_long, f_lat, f_vert - g, omega_yaw]``.

    The model is discretised once per configuration (the last 16 are kept).
    """
    return _model(to_toml(config)).step(_state(x), [float(v) for v in u])


class Controller:
    """A supervised controller: ``step(x, reference) -> (u, report)``, ``reset()``.

    Parameters
    ----------
    controller : str
        ``"nmpc"``, ``"hybrid"`` (needs ``table``) or ``"washout"``.
    mode, strategy, qp, table
        As ``run``'s.
    config : dict, str or None
        The configuration (see ``to_toml``).
    """

    def __init__(self, controller: str = "nmpc", mode: Optional[str] = None,
                 strategy: Optional[str] = None, qp: Optional[str] = None,
                 table: Optional[str] = None, config: ConfigLike = None):
        toml = to_toml(config)
        self._c = _Controller(controller, mode, strategy, qp, table, toml)
        self._what = (controller, mode, strategy, qp)

    def __repr__(self) -> str:
        controller, mode, strategy, qp = self._what
        extra = "".join(f", {k}={v!r}" for k, v in (("mode", mode), ("strategy", strategy), ("qp", qp)) if v)
        return f"Controller({controller!r}{extra}, dof={self.dof}, window={self.window})"

    @property
    def window(self) -> int:
        """The most reference samples a step takes (the horizon + 1)."""
        return self._c.window

    @property
    def dof(self) -> int:
        """The degrees of freedom cued: 4 or 6 (``platform.dof``)."""
        return self._c.dof

    def step(self, x, reference) -> Tuple[List[float], Dict[str, Any]]:
        """One supervised step.

        Parameters
        ----------
        x : sequence of float or dict
            The measured state: 12 values (4-DoF) or 18, or by name (``STATE_NAMES``).
        reference : sequence of samples
            The reference from now on, 1 to ``window`` samples, each ``[long, lat]`` or
            ``[long, lat, vert, yaw_rate]`` (m/s^2, rad/s), or by name
            (``{"f_long": 1.0, "f_lat": 0.5}``, ``REFERENCE_NAMES``); fewer than ``window``
            are held at the last.

        Returns
        -------
        (u, report)
            The command sent (6 values, ``INPUT_NAMES``; heave and yaw 0 in 4-DoF), always
            inside the hard limits, and the report: ``status``, ``iterations``,
            ``qp_iterations``, ``fallback`` (the rung sent), ``supervisor`` (its state),
            ``admissible``, ``solve_us``.
        """
        return self._c.step(_state(x), [_sample(k, r) for k, r in enumerate(reference)])

    def reset(self) -> None:
        """Back to the start: warm starts and filters forgotten, the supervisor as configured."""
        self._c.reset()
