"""The sample recordings, shipped in the wheel as stbphd_cli.data.recordings (SYNTHETIC; made
by scripts/make_sample_recordings.py, written by `stbphd samples --out DIR`; README.md)."""
