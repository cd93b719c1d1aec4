from stbphd_cli.cli import main

raise SystemExit(main())
