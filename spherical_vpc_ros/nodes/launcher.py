"""``svpc_launch``: start the avoidance graph (one process per node), record it, summarise.

There is no ``ros2 launch`` on this machine: this launcher reads the same graph description
(``config/graph.yaml``) as ``launch/avoidance_demo.launch.py``. It starts every node, waits
for ``/sim/done`` (or ``--timeout``), stops the nodes with SIGINT (the recorder last, so the
bag is complete and closed), exits non-zero if a node died, and prints the encounter summary
from the bag with a plot.

    svpc_launch --scenario fig5 --out runs/demo

Onboard, ``--profile mavros`` starts the five nodes without the simulator and without sim
time, connected to MAVROS and a camera driver (``config/graph.yaml``); it runs until Ctrl-C
or ``--duration`` seconds, then stops every node and exits 0 if none died:

    svpc_launch --profile mavros --duration 8
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from spherical_vpc_ros.nodes.graph import (
    NodeLaunch,
    graph_nodes,
    local_dds_environment,
    profile_names,
    profile_nodes,
)
from spherical_vpc_ros.sim.scenario import load_scenario

#: Seconds a node has to stop after SIGINT before it gets SIGTERM, and after SIGTERM
#: before SIGKILL (``ros2 launch``'s sigterm_timeout and sigkill_timeout, 5 s each; the
#: first is longer here: a node's teardown on a loaded two-core machine must not be cut).
SIGTERM_TIMEOUT_S = 10.0
SIGKILL_TIMEOUT_S = 5.0
#: The recorder's grace after SIGINT: closing a long bag (its summary and index) takes time.
RECORDER_SIGTERM_TIMEOUT_S = 30.0
#: Seconds given to a node asked for its stacks (SIGUSR1) before SIGKILL.
STACK_DUMP_WAIT_S = 1.0


class Graph:
    """The running processes."""

    def __init__(self, nodes: list[NodeLaunch], log_dir: Path) -> None:
        self.nodes = nodes
        self.log_dir = log_dir
        self.processes: dict[str, subprocess.Popen] = {}
        self.died: dict[str, int] = {}
        self.escalated: dict[str, str] = {}  # node → the signal stop() had to escalate to

    def start(self) -> None:
        self.log_dir.mkdir(parents=True, exist_ok=True)
        env = dict(os.environ)
        env.setdefault("PYTHONUNBUFFERED", "1")
        local_dds_environment(env)
        for node in self.nodes:
            log = open(self.log_dir / f"{node.name}.log", "w", encoding="utf-8")  # noqa: SIM115
            self.processes[node.name] = subprocess.Popen(
                node.command(), stdout=log, stderr=subprocess.STDOUT, env=env
            )

    def check(self) -> None:
        """Record nodes that exited on their own."""
        for name, process in self.processes.items():
            code = process.poll()
            if code is not None and name not in self.died:
                self.died[name] = code

    def stop(
        self,
        sigterm_timeout_s: float = SIGTERM_TIMEOUT_S,
        sigkill_timeout_s: float = SIGKILL_TIMEOUT_S,
    ) -> dict[str, int]:
        """Stop every node, the recorder last (so the bag is complete); exit codes.

        As ``ros2 launch`` does: SIGINT, then SIGTERM to a node still running
        ``sigterm_timeout_s`` later (the recorder, which may be closing a long bag, gets
        RECORDER_SIGTERM_TIMEOUT_S), then SIGKILL ``sigkill_timeout_s`` after that — first
        asking it for its threads' stacks (SIGUSR1: ``faulthandler``, into its log). Each
        escalation is printed and kept in ``escalated`` (node → the last signal sent)."""
        order = [n for n in self.processes if n != "bag_recorder"] + [
            n for n in self.processes if n == "bag_recorder"
        ]
        codes: dict[str, int] = {}
        for group in (order[:-1], order[-1:]):
            running = [n for n in group if self.processes[n].poll() is None]
            for name in running:
                self.processes[name].send_signal(signal.SIGINT)
            grace = RECORDER_SIGTERM_TIMEOUT_S if group == ["bag_recorder"] else sigterm_timeout_s
            left = self._wait(group, grace, codes)
            self._escalate(left, signal.SIGTERM, f"{grace:g} s after SIGINT")
            left = self._wait(left, sigkill_timeout_s, codes)
            if left:
                for name in left:
                    self.processes[name].send_signal(signal.SIGUSR1)  # its stacks, to its log
                time.sleep(STACK_DUMP_WAIT_S)
            self._escalate(left, signal.SIGKILL, f"{sigkill_timeout_s:g} s after SIGTERM")
            self._wait(left, None, codes)
        return codes

    def _wait(self, names: list[str], timeout_s: float | None, codes: dict[str, int]) -> list[str]:
        """Wait up to ``timeout_s`` in all (None: for ever) for ``names`` to exit, keeping
        their exit codes; the names still running."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        for name in names:
            remaining = None if deadline is None else max(0.0, deadline - time.monotonic())
            with contextlib.suppress(subprocess.TimeoutExpired):
                codes[name] = self.processes[name].wait(timeout=remaining)
        return [name for name in names if name not in codes]

    def _escalate(self, names: list[str], sig: signal.Signals, why: str) -> None:
        for name in names:
            print(
                f"warning: {name} still running {why}: sending {sig.name} (see its log)",
                file=sys.stderr,
                flush=True,
            )
            self.processes[name].send_signal(sig)
            self.escalated[name] = sig.name


def wait_for_done(timeout_s: float, graph: Graph) -> bool:
    """Wait until /sim/done is true, a node dies, or the timeout."""
    import rclpy
    from std_msgs.msg import Bool

    from spherical_vpc_ros.nodes.common import LATCHED_QOS

    rclpy.init(args=["--ros-args", "-r", "__node:=svpc_launch"])
    done = {"value": False}
    node = rclpy.create_node("svpc_launch")

    def on_done(message: Bool) -> None:
        done["value"] = bool(message.data)

    node.create_subscription(Bool, "/sim/done", on_done, LATCHED_QOS)
    deadline = time.monotonic() + timeout_s
    try:
        while time.monotonic() < deadline and not done["value"]:
            rclpy.spin_once(node, timeout_sec=0.2)
            graph.check()
            if graph.died:
                break
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return done["value"]


def new_bag_dir(out: Path) -> Path:
    """``out/bag``, or a timestamped sibling if a bag is already there: a re-run never
    deletes or overwrites a recording."""
    candidate = out / "bag"
    if not candidate.exists():
        return candidate
    stamp = time.strftime("%Y%m%d-%H%M%S")
    for n in range(1000):
        candidate = out / (f"bag-{stamp}" if n == 0 else f"bag-{stamp}-{n}")
        if not candidate.exists():
            return candidate
    raise FileExistsError(f"no free bag directory name under {out}")


def run_onboard(args: argparse.Namespace) -> int:
    """Start an onboard profile; run until Ctrl-C or ``--duration``; stop cleanly."""
    out: Path = args.out
    bag_dir = new_bag_dir(out) if args.record else None
    nodes = profile_nodes(args.profile, bag_dir=bag_dir)
    graph = Graph(nodes, out / "logs")
    names = ", ".join(n.name for n in nodes)
    print(f"profile {args.profile}: starting {names}; logs in {out / 'logs'}", flush=True)
    graph.start()
    started = time.monotonic()
    deadline = math.inf if args.duration is None else started + args.duration
    try:
        while time.monotonic() < deadline and not graph.died:
            time.sleep(0.2)
            graph.check()
    except KeyboardInterrupt:
        pass
    codes = graph.stop()
    print(
        f"profile {args.profile} ran {time.monotonic() - started:.1f} s; exit codes {codes}"
        + (f"; stopped only by {graph.escalated}" if graph.escalated else "")
    )
    if graph.died:
        print(f"nodes that died: {graph.died} (see {out / 'logs'})", file=sys.stderr)
        return 1
    unclean = {n: c for n, c in codes.items() if c != 0}
    if unclean:
        print(f"nodes that did not stop cleanly: {unclean}", file=sys.stderr)
        return 1
    return 0


def run(args: argparse.Namespace) -> int:
    if args.profile != "sim":
        return run_onboard(args)
    scenario_path = Path(args.scenario)
    if scenario_path.suffix not in (".yaml", ".yml"):
        from spherical_vpc_ros.sim.report import default_scenario_dir

        scenario_path = default_scenario_dir() / f"{args.scenario}.yaml"
    scenario = load_scenario(scenario_path)
    out: Path = args.out
    bag_dir = None if args.no_record else new_bag_dir(out)
    nodes = graph_nodes(
        scenario, scenario_path, out, bag_dir=bag_dir, real_time_factor=args.real_time_factor
    )
    graph = Graph(nodes, out / "logs")
    print(
        f"starting {len(nodes)} nodes for {scenario.name} ({scenario.description}); "
        f"logs in {out / 'logs'}",
        flush=True,
    )
    graph.start()
    started = time.monotonic()
    try:
        finished = wait_for_done(args.timeout, graph)
    except KeyboardInterrupt:
        finished = False
    codes = graph.stop()
    wall = time.monotonic() - started
    died = {n: c for n, c in graph.died.items()}
    print(
        f"graph ran {wall:.1f} s; scenario finished: {finished}; exit codes {codes}"
        + (f"; stopped only by {graph.escalated}" if graph.escalated else "")
    )
    if died:
        print(f"nodes that died: {died} (see {out / 'logs'})", file=sys.stderr)
    unclean = {n: c for n, c in codes.items() if c != 0 and n not in died}
    if unclean:
        print(
            f"warning: nodes that did not stop cleanly on SIGINT: {unclean} (see {out / 'logs'})",
            file=sys.stderr,
        )
    if bag_dir is None:
        return 0 if finished and not died else 1
    from spherical_vpc_ros.bag.summary import plot_bag, summarise

    summary = summarise(bag_dir, safety_radius_m=scenario.object.safety_radius_m)
    summary["scenario"] = scenario.name
    summary["wall_time_s"] = wall
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    figure = plot_bag(
        bag_dir, out / "encounter.png", safety_radius_m=scenario.object.safety_radius_m
    )
    keys = (
        "scenario",
        "min_range_m",
        "safety_radius_m",
        "violated_safety",
        "engaged_time_s",
        "stop_time_s",
        "solver_ms_median",
        "solver_ms_max",
    )
    print(json.dumps({k: summary.get(k) for k in keys}, indent=2))
    print("messages recorded per topic:")
    for topic, count in summary["messages"].items():
        print(f"  {topic:<32} {count}")
    print(
        f"bag: {bag_dir} (metadata.yaml + MCAP); plot: {figure}; summary: {out / 'summary.json'}"
    )
    ok = finished and not died and not summary.get("violated_safety", True)
    return 0 if ok else 1


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``svpc_launch``."""
    parser = argparse.ArgumentParser(
        prog="svpc_launch",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--scenario", default="fig5", help="scenario name or YAML path")
    parser.add_argument("--out", type=Path, default=Path("runs/demo"))
    parser.add_argument("--real-time-factor", type=float, default=1.0)
    parser.add_argument("--timeout", type=float, default=120.0, help="wall seconds")
    parser.add_argument("--no-record", action="store_true")
    parser.add_argument(
        "--profile",
        default="sim",
        choices=profile_names(),
        help="deployment from config/graph.yaml (sim: the simulator; mavros: onboard)",
    )
    parser.add_argument(
        "--duration", type=float, default=None, help="onboard: stop after this many seconds"
    )
    parser.add_argument("--record", action="store_true", help="onboard: record a bag too")
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
