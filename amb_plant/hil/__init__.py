"""The ROS-free pieces of hardware-in-the-loop runs: one run of the plant node (``plant_run``), the sync
modes over a port (``runners/``), the command protocol, the timing verdict, the diagnostics level, the
ROS interface as names and layouts, and the pre-serialized messages (``cdr``, ``messages``)."""
