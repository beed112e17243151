"""Analysis of recorded touchdown experiments (rosbag2): the summary of ``amb sim`` and the paper's figures.

- ``stream``: one bag's streaming reduction (``TouchdownStream``), and how its numbers relate to
  ``SimResult.summary()``;
- ``bag_analysis``: one bag read and analysed (``analyze_bag`` -> ``BagAnalysis``);
- ``report``: many bags into figures 2-5, ``summary.json`` and ``report.md`` (``analyze``);
- ``cli``: ``amb analyze`` (``add_parser``).
"""

from .bag_analysis import BagAnalysis, analyze_bag
from .cli import add_parser
from .report import analyze
from .stream import TRACE_POINTS, TouchdownStream

__all__ = ["TRACE_POINTS", "BagAnalysis", "TouchdownStream", "add_parser", "analyze", "analyze_bag"]
