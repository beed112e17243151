"""The ``amb`` command (``main``), its shared options and one-line errors (``options``), exit codes and
JSON output. ``python -m amb_plant.cli`` runs it."""
