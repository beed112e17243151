"""What the plant's /diagnostics says, without ROS: one level and one line from everything that can be
wrong, the worst first.

- ERROR: the run failed (diverged, a bag write failure) or was stopped by the timeout policy, or the
  real-time loop cannot keep up (timing.assess);
- WARN: the controller is lost, the bag writer fell behind and dropped messages, another controller or
  plant is on the topics, or the real-time timing is past its thresholds (timing.assess);
- OK otherwise, with the run's state (running, paused, waiting for a controller, completed).
"""

from __future__ import annotations


def health(state: str, *, failed: str = "", timing: tuple[str, str] = ("OK", ""), lost_policy: str = "",
           dropped: int = 0, interference: bool = False) -> tuple[str, str]:
    """Level ("OK", "WARN", "ERROR") and message. ``state``: what the run is doing; ``failed``: why it
    failed or was stopped ("" if not); ``timing``: timing.assess of the last window; ``lost_policy``: the
    timeout policy applied while the controller is lost ("" if it is not); ``dropped``: bag messages
    dropped since the last report; ``interference``: more than one controller or plant on the topics."""
    if failed:
        return "ERROR", failed
    warnings = [text for text in (f"controller lost: policy {lost_policy}" if lost_policy else "",
                                  f"bag writer behind: {dropped} messages dropped" if dropped else "",
                                  "interference: more than one controller or plant on the topics"
                                  if interference else "") if text]
    level, why = timing
    if level == "ERROR":
        return "ERROR", "; ".join([why, *warnings])
    if level == "WARN" or warnings:
        return "WARN", "; ".join([*warnings, *([why] if why else [])])
    return "OK", state
