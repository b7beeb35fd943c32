"""``ifoadrc bag info|check|repair BAG``: inspect, verify or repair a recorded bag (no ROS needed).

* ``info``: topics, types, counts, time range, recorder notes (drops), problems.
* ``check``: decompress and CRC-check every chunk, decode every message with rosbags, compare
  with ``metadata.yaml``; exit 1 with one line naming the file and the problem if anything fails.
* ``repair``: make a SIGKILLed or damaged bag readable again (every complete chunk is kept;
  ``--no-backup`` deletes the damaged original instead of keeping ``*.mcap.damaged``). A repair
  that fails (a full disk) removes its ``*.repairing`` / ``metadata.yaml.tmp`` files and leaves the
  bag as it was; the one error line says so.
"""
from __future__ import annotations

import argparse
import sys
from datetime import datetime, timezone

from ifoadrc_core.bags import ROOT_KEY, BagError, open_bag, repair_bag
from ifoadrc_core.validation import cap_message


def _info(path: str, tolerant: bool) -> int:
    with open_bag(path, tolerant=tolerant) as bag:
        start, end = bag.time_range_ns
        when = datetime.fromtimestamp(start / 1e9, tz=timezone.utc).isoformat() if start else "-"
        print(f"bag:       {bag.path}")
        print(f"file:      {bag.mcap_path.name} ({bag.mcap_path.stat().st_size / 1e6:.2f} MB, "
              f"{len(bag.contents.chunks)} chunks, "
              f"{'complete' if bag.contents.complete else 'NOT finished'})")
        print(f"start:     {when}")
        print(f"duration:  {(end - start) / 1e9:.3f} s")
        print(f"messages:  {bag.message_count}")
        width = max([len(t) for t in bag.topics] + [5])
        for name, topic in sorted(bag.topics.items()):
            print(f"  {name:<{width}}  {topic.message_count:>9}  {topic.msgtype}")
        custom = (bag.metadata or {}).get(ROOT_KEY, {}).get("custom_data") or {}
        for key, value in sorted(custom.items()):
            print(f"note:      {key} = {value}")
        for problem in bag.problems:
            print(f"problem:   {problem}")
    return 1 if bag.problems else 0


def _check(path: str) -> int:
    with open_bag(path) as bag:
        problems = bag.problems + bag.verify()
        if problems:
            more = f" (and {len(problems) - 1} more problems)" if len(problems) > 1 else ""
            print(f"ifoadrc bag check: {problems[0]}{more}", file=sys.stderr)
            return 1
        count = sum(1 for _ in bag.decoded())
        if count != bag.message_count:
            print(f"ifoadrc bag check: {bag.path}: read {count} messages, the index lists "
                  f"{bag.message_count}", file=sys.stderr)
            return 1
    print(f"{bag.path}: OK, {count} messages on {len(bag.topics)} topics decode")
    return 0


def main(argv: list[str]) -> int:
    """``ifoadrc bag info|check|repair BAG``; returns the exit code (1: a problem, one line)."""
    parser = argparse.ArgumentParser(prog="ifoadrc bag", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="verb", required=True)
    p_info = sub.add_parser("info", help="topics, counts, time range, problems")
    p_info.add_argument("bag")
    p_info.add_argument("--tolerant", action="store_true",
                        help="also read an unfinished (killed) bag")
    p_check = sub.add_parser("check", help="verify every chunk and decode every message")
    p_check.add_argument("bag")
    p_repair = sub.add_parser("repair", help="recover every complete chunk of a damaged bag")
    p_repair.add_argument("bag")
    p_repair.add_argument("--no-backup", action="store_true",
                          help="delete the damaged original instead of keeping *.mcap.damaged")
    args = parser.parse_args(argv)
    try:
        if args.verb == "info":
            return _info(args.bag, args.tolerant)
        if args.verb == "check":
            return _check(args.bag)
        report = repair_bag(args.bag, backup=not args.no_backup)
        print(report.summary())
        return 0
    except BagError as exc:
        print(cap_message(f"ifoadrc bag {args.verb}: {exc}"), file=sys.stderr)
        return 1
    except OSError as exc:  # e.g. a full disk: repair removed its partial output, the bag is as it was
        kept = "; the bag is unchanged (the partial repair output was removed)" if args.verb == "repair" else ""
        print(cap_message(f"ifoadrc bag {args.verb}: {exc.filename or args.bag}: {exc.strerror or exc}{kept}"),
              file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
