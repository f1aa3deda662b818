"""Experiments that reproduce the paper's tables and figures; the ``rehab`` CLI."""
