"""The simulation API: ``Plant`` (one tick at a time), ``simulate`` (headless runs with any law), the
results and their summary, and the figures in the paper's style (``plots``, no pyplot)."""
