"""``ifoadrc observe BAG``: replay an extended state observer offline over a recorded bag.

Feeds the recorded measurement y[k] and applied command u[k] (default: the speed
``measurement`` ``speed_rpm`` times K1, and the speed loop's applied ``u`` from ``estimates``,
paired by stamp) into the core ESO (``ifoadrc_core.bags.observer_replay``). The ESO is the one
the recorded controller ran (built from its parameter snapshot in the bag with the controller
node's own ``servo_config``), or the one given by ``--kind``, ``--b0``, ... with
``--config parameters``. Prints how far the replayed z_i are from the z_i the controller
published, and writes ``t_s, y, u, z1..z{n+1}, q_hat`` to ``--out`` (CSV). No ROS needed.

Exit codes: 0 done; 2 bad bag, signal or option (one line on stderr).
"""
from __future__ import annotations

import argparse
import sys

import numpy as np

from ifoadrc_core.bags import BagError, SignalRef, observer_replay, open_bag, read_parameter_log
from ifoadrc_core.observers import ESOConfig
from ifoadrc_core.validation import OptionParser, path_option

from .controller_params import ALGORITHMS, servo_config, snapshot_values

__all__ = ["main", "build_parser", "eso_from_snapshot", "compare_with_recorded"]


def eso_from_snapshot(bag, node: str = "/controller") -> tuple[ESOConfig, float]:
    """The speed-loop ESO a recorded controller ran.

    Parameters
    ----------
    bag : ifoadrc_core.bags.Bag
        An open bag with the recorder's parameter snapshot.
    node : str, optional
        Fully qualified name of the controller node.

    Returns
    -------
    config : ESOConfig
        The ESO of ``servo_config(snapshot)``.
    k1 : float
        K1 of the speed loop (per unit of speed per r/min), the scale of y.
    """
    snapshot = read_parameter_log(bag).snapshot.get(node)
    if snapshot is None:
        raise BagError(f"{bag.path}: no parameter snapshot of {node} (use --config parameters)")
    cfg = servo_config(snapshot_values(snapshot))
    return cfg.speed_loop.eso, cfg.scaling.k1


def compare_with_recorded(bag, trace, topic: str) -> str | None:
    """How far replayed estimates are from the z_i recorded on ``topic``.

    Parameters
    ----------
    bag : ifoadrc_core.bags.Bag
    trace : ifoadrc_core.bags.ObserverTrace
        The replayed estimates.
    topic : str
        Topic whose JointState entries ``z_1 .. z_{n+1}`` the controller published.

    Returns
    -------
    str or None
        One line with the largest absolute and relative difference per z_i over the samples of
        equal stamp; None when the topic holds no such entries or no stamp matches.
    """
    series = bag.series(topic)
    names = [f"z_{i + 1}" for i in range(trace.estimates.shape[1] - 1)]
    try:
        recorded = np.column_stack([series.named("position", n) for n in names])
    except KeyError:
        return None
    both, ia, ib = np.intersect1d(trace.t_ns, series.stamp_ns(), return_indices=True)
    if not both.size:
        return None
    diff = np.abs(trace.estimates[ia, :-1] - recorded[ib]).max(axis=0)
    scale = np.maximum(np.abs(recorded[ib]).max(axis=0), 1e-300)
    return (f"replayed vs recorded estimates over {both.size} samples: max |dz_i| = "
            f"{np.array2string(diff, precision=3)} (relative {np.array2string(diff / scale, precision=3)})")


def build_parser() -> argparse.ArgumentParser:
    """The ``ifoadrc observe`` argument parser."""
    p = OptionParser(prog="ifoadrc observe", description=__doc__.splitlines()[0])
    p.add_argument("bag", help="bag directory (or .mcap file)")
    p.add_argument("--out", default="", metavar="CSV", type=path_option("--out", "file"), help="CSV file for the estimates (default: none)")
    p.add_argument("--config", choices=("snapshot", "parameters"), default="snapshot",
                   help="snapshot: the ESO the recorded controller ran (default); parameters: --kind, --b0, ...")
    p.add_argument("--node", default="/controller", help="node whose parameter snapshot configures the ESO")
    for sig, (topic, fld, name, scale) in {"y": ("/measurement", "position", "speed_rpm", 0.0),
                                           "u": ("/estimates", "position", "u", 1.0)}.items():
        p.add_argument(f"--{sig}-topic", default=topic, help=f"topic of {sig} (default {topic})")
        p.add_argument(f"--{sig}-field", default=fld, help=f"field path of {sig} in the message (default {fld})")
        p.add_argument(f"--{sig}-name", default=name,
                       help=f"entry of {sig} in the message's name list ('' = none; default {name})")
        p.add_argument(f"--{sig}-index", type=int, default=-1, help=f"array element of {sig} (-1 = scalar field)")
        p.add_argument(f"--{sig}-scale", type=float, default=scale, help=f"factor applied to {sig}" + (
            " (0 = the speed loop's K1, r/min -> per unit, from the snapshot; 1 with --config parameters)"
            if sig == "y" else ""))
    p.add_argument("--stamp", default="header.stamp", help="stamp field pairing y and u ('' = log time)")
    p.add_argument("--pairing", choices=("stamp", "hold"), default="stamp",
                   help="stamp: u of the same stamp; hold: latest u at or before")
    p.add_argument("--kind", choices=ALGORITHMS, default="ifo", help="ESO kind (--config parameters)")
    p.add_argument("--b0", type=float, default=1.0, help="nominal gain b0 (--config parameters)")
    p.add_argument("--ts-s", type=float, default=1.25e-4, help="ESO sampling period in s (--config parameters)")
    p.add_argument("--omega-o-rad-s", type=float, default=300.0, help="observer bandwidth in rad/s")
    p.add_argument("--gamma", type=float, default=0.9, help="fractional order gamma (fo, ifo)")
    p.add_argument("--plant-order", type=int, default=2, help="plant order m")
    p.add_argument("--method", default="oustaloup", choices=("irid", "oustaloup", "gl"),
                   help="s^r discretization method (default: the ESOConfig default, Oustaloup on [0.01, 1e4] rad/s)")
    p.add_argument("--order", type=int, default=7, help="s^r approximation order")
    p.add_argument("--realization", default="integral", choices=("faithful", "integral"),
                   help="realization of 1/s^gamma (default integral, the ESOConfig default; faithful: the paper's)")
    return p


def _signal(args: argparse.Namespace, sig: str, auto_scale: float) -> SignalRef:
    index, scale = getattr(args, f"{sig}_index"), getattr(args, f"{sig}_scale")
    return SignalRef(getattr(args, f"{sig}_topic"), getattr(args, f"{sig}_field"), getattr(args, f"{sig}_name") or None,
                     None if index < 0 else index, scale or auto_scale, args.stamp)


def main(argv: list[str]) -> int:
    """Run ``ifoadrc observe``.

    Parameters
    ----------
    argv : list of str
        Arguments after ``observe``.

    Returns
    -------
    int
        0 done; 2 bad bag, signal or option (one line on stderr).
    """
    args = build_parser().parse_args(argv)
    try:
        with open_bag(args.bag) as bag:
            if args.config == "snapshot":
                cfg, k1 = eso_from_snapshot(bag, args.node)
            else:
                cfg, k1 = ESOConfig(kind=args.kind, b0=args.b0, ts_s=args.ts_s, omega_o_rad_s=args.omega_o_rad_s,
                                    gamma=None if args.kind == "io" else args.gamma, plant_order=args.plant_order,
                                    method=args.method, order=args.order, realization=args.realization), 1.0
            y, u = _signal(args, "y", k1), _signal(args, "u", 1.0)
            trace = observer_replay(bag, cfg, y, u, pairing=args.pairing)
            print(f"{cfg.kind}-ESO over {len(trace.t_ns)} samples of {y.topic} and {u.topic}")
            line = compare_with_recorded(bag, trace, u.topic)
            if line:
                print(line)
        if args.out:
            trace.to_csv(args.out)
            print(f"wrote {len(trace.t_ns)} estimates to {args.out}")
    except (ValueError, BagError, OSError) as exc:
        print(f"ifoadrc observe: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
