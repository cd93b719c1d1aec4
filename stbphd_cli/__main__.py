from stbphd_cli.cli import entry

entry()
