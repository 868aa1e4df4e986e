"""The LCM subcommands of ``safetrack``: ``arena``, ``hil`` and ``plot-log``.

``register(subparsers)`` adds them to the ``safetrack`` argparse CLI; each subparser sets
``func`` (``args.func(args)`` returns the exit code) and :data:`COMMANDS` maps the command names
to the same functions. ``python -m safetrack.cli.lab COMMAND ...`` runs them stand-alone.

Exit codes: 0 for a run that was carried out (``hil`` also when the run did not complete: that is
a result, see summary.json; ``arena`` also when stopped by SIGINT / SIGTERM, its stats say so),
1 when a process failed or ``hil`` was interrupted, 2 for bad arguments, an invalid scenario or
an unreadable log.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Callable

from ..scenarios import DEFAULT_PRESET, METHOD_NAMES


def _number(name: str, low: float = 0.0, low_open: bool = False, high: float = math.inf,
            high_open: bool = False) -> Callable[[str], float]:
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name}: not a number: {text!r}") from None
        ok = math.isfinite(value) and (value > low if low_open else value >= low) and (
            value < high if high_open else value <= high)
        if not ok:
            lo = "(" if low_open else "["
            hi = ")" if high_open or math.isinf(high) else "]"
            raise argparse.ArgumentTypeError(
                f"{name} = {text} is out of range; allowed: {lo}{low:g}, {high:g}{hi}")
        return value

    return parse


def _add_model_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("arena model")
    g.add_argument("--rate", dest="rate_hz", type=_number("--rate", 0, True), default=120.0,
                   help="motion-capture rate [Hz] (default: 120)")
    g.add_argument("--position-noise", type=_number("--position-noise"), default=0.0,
                   help="std of the measured x, y [m] (default: 0)")
    g.add_argument("--yaw-noise", type=_number("--yaw-noise"), default=0.0,
                   help="std of the measured yaw [rad] (default: 0)")
    g.add_argument("--latency", type=_number("--latency"), default=0.0,
                   help="measurement -> publication delay [s] (default: 0)")
    g.add_argument("--dropout", type=_number("--dropout", 0, False, 1, True), default=0.0,
                   help="probability that a frame is not published (default: 0)")
    g.add_argument("--command-delay", type=_number("--command-delay"), default=0.0,
                   help="command receipt -> applied delay [s] (default: 0)")
    g.add_argument("--wheel-speed-limit", type=_number("--wheel-speed-limit", 0, True),
                   default=None, help="clip each wheel speed to +-this [rad/s] (default: none)")
    g.add_argument("--lockstep", action="store_true",
                   help="apply each command from the measurement time of its pose (the ideal "
                        "zero-latency loop of safetrack.simulate)")
    g.add_argument("--seed", type=int, default=1, help="noise / dropout seed (default: 1)")


def register(subparsers: Any) -> None:
    """Add ``arena``, ``hil`` and ``plot-log`` to the subparsers of the ``safetrack`` parser."""
    ar = subparsers.add_parser(
        "arena", help="simulated robot + motion capture over LCM (for safetrack-bridge)",
        description="Simulated robot (kinematics from the received wheel commands) and motion "
                    "capture (mocap_frame_t) over LCM, from a scenario TOML; real time.")
    ar.add_argument("--scenario", default="experiment", metavar="NAME|FILE",
                    help="scenario name or TOML file (default: experiment)")
    ar.add_argument("--lcm-url", default=None, help="LCM URL (default: the scenario's [lcm].url, "
                                                    "else LCM's default)")
    ar.add_argument("--duration", type=_number("--duration"), default=None,
                    help="simulated seconds (default: t_final - t0 of the scenario)")
    ar.add_argument("--kinematics", default="auto", choices=("auto", "mecanum", "unicycle"),
                    help="robot model (default: auto, from robot.wheels)")
    ar.add_argument("--frame-channel", default=None, help="mocap_frame_t channel "
                                                          "(default: [lcm.channels] or MOCAP)")
    ar.add_argument("--command-channel", default=None,
                    help="wheel_command_t channel (default: [lcm.channels] or WHEEL_COMMAND)")
    ar.add_argument("--truth-channel", default="ARENA_TRUTH",
                    help='noiseless frames ("" for none; default: ARENA_TRUTH)')
    ar.add_argument("--stats", type=Path, default=None, help="write the run's stats as JSON")
    ar.add_argument("--quiet", action="store_true")
    _add_model_options(ar)
    ar.set_defaults(func=cmd_arena)

    hil = subparsers.add_parser(
        "hil", help="run a scenario closed over LCM: safetrack-bridge + arena + lcm-logger",
        description="Starts safetrack-bridge, the arena and lcm-logger on an isolated loopback "
                    "LCM URL, runs the scenario to the end, writes the log, figures and "
                    "summary.json.")
    hil.add_argument("--scenario", default="experiment", metavar="NAME|FILE",
                     help="scenario name or TOML file (default: experiment)")
    hil.add_argument("--out", type=Path, default=None,
                     help="output directory (default: out/hil/<scenario>)")
    hil.add_argument("--duration", type=_number("--duration", 0, True), default=None,
                     help="simulated seconds (default: t_final - t0)")
    hil.add_argument("--lcm-url", default=None,
                     help="LCM URL (default: udpm://239.255.76.67:<free port>?ttl=0)")
    hil.add_argument("--preset", default=None,
                     help=f"bridge controller preset (default: [lcm].preset, else "
                          f"{DEFAULT_PRESET} when the scenario has it, else paper)")
    hil.add_argument("--method", default=None, choices=METHOD_NAMES,
                     help="bridge controller method")
    hil.add_argument("--mode", default=None, choices=("on_pose", "fixed_rate"),
                     help="bridge step mode (default: the scenario's [lcm].mode)")
    hil.add_argument("--watchdog", type=_number("--watchdog", 0, True), default=None,
                     help="bridge watchdog timeout [s] (default: the scenario's [lcm], 0.05)")
    hil.add_argument("--bridge", type=Path, default=None,
                     help="safetrack-bridge executable (default: installed / $SAFETRACK_BRIDGE)")
    hil.add_argument("--no-plots", dest="plots", action="store_false", help="skip the figures")
    hil.add_argument("--quiet", action="store_true")
    _add_model_options(hil)
    hil.set_defaults(func=cmd_hil)

    pl = subparsers.add_parser(
        "plot-log", help="figures and a summary of a recorded LCM log (arena or real robot)",
        description="Decode controller_status_t, wheel_command_t and mocap_frame_t from an LCM "
                    "log (by fingerprint; roles by channel name) and write trajectory, errors, h, "
                    "wheel-speed and latency figures and log_summary.json.")
    pl.add_argument("log", type=Path, metavar="LOG")
    pl.add_argument("--out", type=Path, default=None,
                    help="output directory (default: <LOG without suffix>-plots)")
    pl.add_argument("--scenario", default=None, metavar="NAME|FILE",
                    help="scenario whose obstacles are drawn (optional)")
    pl.add_argument("--robot", default=None, help="robot body name (default: robot, or the "
                                                  "scenario's)")
    pl.add_argument("--channel", action="append", default=[], metavar="ROLE=CHANNEL",
                    help="channel of a role: status, command, mocap, mocap_pose, truth "
                         "(repeatable)")
    pl.set_defaults(func=cmd_plot_log)


def cmd_arena(args: argparse.Namespace) -> int:
    from ..lab.arena import ArenaOptions, run_arena
    from ..scenarios import load_scenario

    sc = load_scenario(args.scenario)
    opts = ArenaOptions(
        rate_hz=args.rate_hz, duration=args.duration, position_noise=args.position_noise,
        yaw_noise=args.yaw_noise, latency=args.latency, dropout=args.dropout,
        command_delay=args.command_delay, wheel_speed_limit=args.wheel_speed_limit,
        kinematics=args.kinematics, lockstep=args.lockstep, seed=args.seed,
        lcm_url=args.lcm_url, frame_channel=args.frame_channel,
        command_channel=args.command_channel, truth_channel=args.truth_channel,
        stats_path=args.stats, quiet=args.quiet,
    )
    stats = run_arena(sc, opts)  # a SIGINT / SIGTERM ends the run cleanly: completed = False
    if stats.frames > 0 and stats.commands_received == 0:
        # The robot was never controlled: a failed run (the reason was printed last).
        return 1
    return 0


def cmd_hil(args: argparse.Namespace) -> int:
    from ..lab.hil import HilError, HilOptions, run_hil

    opts = HilOptions(
        scenario=args.scenario, out=args.out, duration=args.duration, lcm_url=args.lcm_url,
        preset=args.preset, method=args.method, mode=args.mode, watchdog=args.watchdog,
        rate_hz=args.rate_hz,
        position_noise=args.position_noise, yaw_noise=args.yaw_noise, latency=args.latency,
        dropout=args.dropout, command_delay=args.command_delay,
        wheel_speed_limit=args.wheel_speed_limit, lockstep=args.lockstep, seed=args.seed,
        plots=args.plots, bridge=args.bridge, quiet=args.quiet,
    )
    try:
        summary = run_hil(opts)
    except HilError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    if summary.get("interrupted") or summary.get("error") or not summary.get("completed"):
        why = "; ".join(summary.get("failure") or []) or summary.get("error") or (
            "interrupted" if summary.get("interrupted") else "not completed")
        print(f"hil: FAILED: {why}", file=sys.stderr)
        return 1
    print("hil: completed", file=sys.stderr)
    return 0


def cmd_plot_log(args: argparse.Namespace) -> int:
    from ..jsonio import write_json
    from ..lab import lcmlog
    from ..lab.arena import robot_body
    from ..plotting.log import plot_log
    from ..scenarios import load_scenario

    channels: dict[str, str] = {}
    for item in args.channel:
        role, sep, name = str(item).partition("=")
        if not sep or role not in lcmlog.ROLE_TYPES:
            raise ValueError(f"--channel {item!r}: expected ROLE=CHANNEL with ROLE one of "
                             f"{', '.join(lcmlog.ROLE_TYPES)}")
        channels[role] = name
    sc = load_scenario(args.scenario) if args.scenario else None
    robot = args.robot or (robot_body(sc) if sc is not None else None)
    print(f"plot-log: reading {args.log} ...", file=sys.stderr, flush=True)
    try:
        log = lcmlog.read_log(args.log, channels)
    except (OSError, ValueError) as exc:
        raise ValueError(f"{args.log}: cannot read the log: {exc}") from None
    if log.events == 0:
        raise ValueError(f"{args.log}: not an LCM log, or an empty one (0 events read)")
    out = args.out if args.out is not None else args.log.with_name(args.log.stem + "-plots")
    print(f"plot-log: {log.events} events read; drawing the figures into {out} ...",
          file=sys.stderr, flush=True)
    figures = plot_log(log, out, sc, robot)
    summary = lcmlog.log_summary(log)
    summary["figures"] = [str(f) for f in figures]
    write_json(Path(out) / "log_summary.json", summary)
    lat = summary.get("bridge_latency_us") or {}
    print(f"log      : {log.path} ({log.events} events; "
          + ", ".join(f"{ch} {log.counts[ch]}" for ch in sorted(log.counts)) + ")")
    if "control_steps" in summary:
        print(f"steps    : {summary['control_steps']} control steps, t = "
              f"{summary['t_start']} .. {summary['t_end']} s; worst margin e1 "
              f"{summary['worst_margin_e1']}, e2 {summary['worst_margin_e2']}")
        print(f"latency  : bridge median {lat.get('median')} us, p99 {lat.get('p99')} us")
        print(f"counters : {json.dumps(summary['counters'])}")
    print(f"figures  : {len(figures)} PNG + log_summary.json in {out}")
    return 0


#: Command name -> function (args -> exit code).
COMMANDS: dict[str, Callable[[argparse.Namespace], int]] = {
    "arena": cmd_arena,
    "hil": cmd_hil,
    "plot-log": cmd_plot_log,
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="safetrack", description="safetrack LCM tools")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m safetrack.cli.lab COMMAND ...``; returns the exit code."""
    parser = build_parser()
    try:
        args = parser.parse_args(None if argv is None else list(argv))
    except SystemExit as exc:
        code = exc.code
        return code if isinstance(code, int) else (0 if code is None else 2)
    from .errors import run_command

    return run_command(args.func, args)


if __name__ == "__main__":
    sys.exit(main())
