from meshless_plugin.cli.main import main

raise SystemExit(main())
