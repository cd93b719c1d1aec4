"""The report: tables (tables.py), figures (figures.py), claims (claims.py), written by write.py.
Reads only Parquet files and the package data (data/paper_tables.csv)."""
