"""``amb bag ...``: the command line of bag maintenance, built without loading rosbags (``amb``'s start-up)."""

from __future__ import annotations

import argparse
from pathlib import Path


def cmd_reindex(args) -> int:
    from .reindex import cmd_reindex as run

    return run(args)


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``amb bag reindex BAG [BAG ...]`` on an argparse subparsers object; returns the ``bag``
    subparser (the reindex subcommand's func = cmd_reindex)."""
    p = subparsers.add_parser("bag", help="bag maintenance: reindex a bag that was not closed",
                              description="Maintenance of rosbag2 bags.")
    sub = p.add_subparsers(dest="bag_command", metavar="COMMAND", required=True)
    r = sub.add_parser("reindex", help="write metadata.yaml (and a complete MCAP file) for a killed recording",
                       description="Make a bag without metadata.yaml (the recorder was killed) a complete "
                                   "rosbag2 bag from what its storage file holds.")
    r.add_argument("bags", nargs="+", type=Path, metavar="BAG", help="bag directory without metadata.yaml")
    r.set_defaults(func=cmd_reindex)
    return p
