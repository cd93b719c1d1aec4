"""Recorded logs as a measurement source (readers.py: CSV, Parquet, ROS 2 bags) and the export
of a simulated trial as a recording (export.py)."""
