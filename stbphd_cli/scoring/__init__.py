"""Scoring: tracking metrics (metrics.py) and the grasp outcome (grasp.py), pure functions over
the estimates and the truth."""
