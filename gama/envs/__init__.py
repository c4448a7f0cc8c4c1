"""Continuous domains of the paper, as gymnasium environments (registered under the ``dail/`` namespace)."""
