"""Near-optimal expert controllers, one per (domain, task)."""
