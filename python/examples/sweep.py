"""A sweep of reference scales or weights over drive logs, on one machine or a cluster, through
Dask distributed.

Every drive log (``t,a_long,a_lat[,speed]``, through the perception model) at every combination
of the varied configuration keys (``--scales``: ``[perception] scale``; ``--vary KEY=V1;V2``: any
key, such as the cost's weights) is one task: ``mca.run``'s supervised closed loop, one process
per task. The figures are those of running the cases one after another (``--scheduler serial``),
but for the step times, which each worker measures under its own load.

    # one machine: two worker processes
    python python/examples/sweep.py --logs logs/*.csv --scales 0.5,0.75,1 --scheduler local --workers 2
    # a Slurm cluster (dask-jobqueue): 4 jobs of 8 single-threaded workers each
    python python/examples/sweep.py --logs /shared/logs/*.csv --scales 0.5,0.75,1 \\
        --scheduler slurm --jobs 4 --cores 8 --memory 16GB --queue normal --walltime 01:00:00
    # a weight sweep: the lateral force weight at three values, the input weights at two
    python python/examples/sweep.py --logs logs/*.csv --vary 'cost.w_f=[1,0.5];[1,1];[1,2]' \\
        --vary 'cost.w_u=[0.001,0.001,0.001,0.001];[0.01,0.01,0.01,0.01]'

On a cluster every node needs the ``mca`` package (``pip install ./python`` into the environment
the jobs start) and the logs at the same path. Writes ``--out`` (sweep.csv: one row per log and
combination) and prints the mean RMSE per combination.
"""

import argparse
import csv
import glob
import itertools
import json
import sys
import time

import mca

METRICS = [
    "steps", "rmse_long", "rmse_lat", "corr_long", "corr_lat", "iterations_mean", "qp_iterations_mean",
    "cap_hits", "stalls", "primary", "max_commanded_violation", "solve_us_p50", "solve_us_p99",
]
# measured on a worker's clock, so not the serial loop's
TIMED = {"solve_us_p50", "solve_us_p99"}


def parse_vary(text):
    """``SECTION.KEY=V1;V2;...`` as ``("SECTION.KEY", [V1, V2, ...])``, each value JSON (a number,
    a flag, a string in quotes, a list)."""
    key, sep, values = text.partition("=")
    if not sep or "." not in key or not values:
        raise ValueError(f"--vary {text}: expected SECTION.KEY=V1;V2 (perception.scale=0.5;1)")
    try:
        parsed = [json.loads(v) for v in values.split(";")]
    except json.JSONDecodeError as e:
        raise ValueError(f"--vary {text}: a value is not JSON ({e})") from None
    return key.strip(), parsed


def cases(logs, vary, controller="nmpc", mode=None, strategy=None, duration=None):
    """One case per log (or scenario name) and combination of the varied keys (a list of
    ``(SECTION.KEY, values)``), in that order."""
    out = []
    for log in logs:
        # a file without a prefix is a drive log; a prefixed file or a scenario name as it is
        named = ":" in log.split("/")[0] or not any(c in log for c in "/.")
        scenario = log if named else f"drive:{log}"
        for combo in itertools.product(*[values for _, values in vary]):
            config = {}
            for (name, _), value in zip(vary, combo):
                section, key = name.split(".", 1)
                config.setdefault(section, {})[key] = value
            out.append({
                "scenario": scenario, "controller": controller, "mode": mode, "strategy": strategy,
                "duration": duration, "config": config,
            })
    return out


def row(case, summary, vary):
    """A row of sweep.csv: the scenario, the varied keys' values, the figures."""
    it, qp, t = summary["iterations"], summary["qp_iterations"], summary["solve_us"]
    r = {"scenario": summary["scenario"]}
    for name, _ in vary:
        section, key = name.split(".", 1)
        r[name] = json.dumps(case["config"][section][key])
    r.update({
        "steps": summary["steps"], "rmse_long": summary["rmse_long"], "rmse_lat": summary["rmse_lat"],
        "corr_long": summary["corr_long"], "corr_lat": summary["corr_lat"],
        "iterations_mean": it["mean"], "qp_iterations_mean": qp["mean"], "cap_hits": summary["cap_hits"],
        "stalls": summary["stalls"], "primary": summary["fallbacks"]["primary"],
        "max_commanded_violation": summary["max_commanded_violation"],
        "solve_us_p50": t["p50"], "solve_us_p99": t["p99"],
    })
    return r


def cluster(args):
    """The Dask cluster the scheduler names (None: run in this process)."""
    if args.scheduler == "serial":
        return None
    if args.scheduler == "local":
        from distributed import LocalCluster

        return LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True,
                            dashboard_address=None)
    import dask_jobqueue

    kind = {"slurm": dask_jobqueue.SLURMCluster, "pbs": dask_jobqueue.PBSCluster}[args.scheduler]
    # one single-threaded worker process per core: a solve holds its core for the whole case
    return kind(cores=args.cores, processes=args.cores, memory=args.memory, queue=args.queue,
                walltime=args.walltime, account=args.account)


def parser():
    """The command line."""
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--logs", nargs="+", default=[],
                   help="drive logs, t,a_long,a_lat[,speed] (globs; a name with a prefix, track:F or csv:F, "
                        "is taken as it is)")
    p.add_argument("--scenarios", nargs="+", default=[],
                   help="scenarios by name, as mca run takes them (hockenheim, multi-event, csv:F, ...)")
    p.add_argument("--scales", default=None,
                   help="reference scales, comma-separated (--vary perception.scale=...; default 0.5,0.75,1.0 "
                        "where nothing is varied)")
    p.add_argument("--vary", action="append", default=[], metavar="SECTION.KEY=V1;V2",
                   help="a configuration key's values, JSON, ;-separated (repeat for a grid of keys)")
    p.add_argument("--controller", default="nmpc")
    p.add_argument("--mode", default=None)
    p.add_argument("--strategy", default=None)
    p.add_argument("--duration", type=float, default=None, help="cut every log after this many seconds")
    p.add_argument("--scheduler", choices=["serial", "local", "slurm", "pbs"], default="local")
    p.add_argument("--workers", type=int, default=2, help="local: worker processes")
    p.add_argument("--jobs", type=int, default=1, help="slurm/pbs: batch jobs")
    p.add_argument("--cores", type=int, default=4, help="slurm/pbs: cores (and workers) per job")
    p.add_argument("--memory", default="8GB", help="slurm/pbs: memory per job")
    p.add_argument("--queue", default=None, help="slurm/pbs: partition or queue")
    p.add_argument("--walltime", default="01:00:00", help="slurm/pbs: wall time per job")
    p.add_argument("--account", default=None, help="slurm/pbs: account")
    p.add_argument("--out", default="sweep.csv")
    return p


def main(argv=None):
    p = parser()
    args = p.parse_args(argv)
    logs = []
    for pattern in args.logs:
        found = sorted(glob.glob(pattern)) if ":" not in pattern.split("/")[0] else [pattern]
        if not found:
            p.error(f"--logs {pattern}: no such file")
        logs.extend(found)
    logs.extend(args.scenarios)
    if not logs:
        p.error("nothing to sweep: give --logs or --scenarios")
    vary = []
    if args.scales is not None or not args.vary:
        text = args.scales if args.scales is not None else "0.5,0.75,1.0"
        try:
            vary.append(("perception.scale", [float(s) for s in text.split(",")]))
        except ValueError:
            p.error(f"--scales {text}: not a comma-separated list of numbers")
    try:
        vary.extend(parse_vary(v) for v in args.vary)
    except ValueError as e:
        p.error(str(e))
    todo = cases(logs, vary, args.controller, args.mode, args.strategy, args.duration)
    started = time.perf_counter()
    c = cluster(args)
    client = None
    try:
        if c is not None:
            from distributed import Client

            if args.scheduler in ("slurm", "pbs"):
                c.scale(jobs=args.jobs)
            client = Client(c)
        summaries = mca.sweep(todo, client)
    except mca.McaError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    finally:
        if client is not None:
            client.close()
        if c is not None:
            c.close()
    wall = time.perf_counter() - started
    rows = [row(case, s, vary) for case, s in zip(todo, summaries)]
    columns = ["scenario"] + [name for name, _ in vary] + METRICS
    with open(args.out, "w", newline="") as f:
        w = csv.DictWriter(f, columns)
        w.writeheader()
        w.writerows(rows)
    combos = len(todo) // max(1, len(logs))
    print(f"{len(rows)} runs ({len(logs)} logs x {combos} settings) in {wall:.1f} s "
          f"on scheduler {args.scheduler}; wrote {args.out}")
    for combo in itertools.product(*[values for _, values in vary]):
        label = ", ".join(f"{name} = {json.dumps(v)}" for (name, _), v in zip(vary, combo))
        part = [r for r in rows if all(r[name] == json.dumps(v) for (name, _), v in zip(vary, combo))]
        mean = lambda k: sum(r[k] for r in part if r[k] is not None) / max(1, len(part))  # noqa: E731
        print(f"{label}: RMSE long {mean('rmse_long'):.4f} lat {mean('rmse_lat'):.4f} m/s^2, "
              f"corr long {mean('corr_long'):.3f} lat {mean('corr_lat'):.3f}, "
              f"largest commanded violation {max(r['max_commanded_violation'] for r in part):.2e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
