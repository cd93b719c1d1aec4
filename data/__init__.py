"""Package data shipped in the wheel as stbphd_cli.data: paper_tables.csv, the paper's values
with their sources."""
