from rigctl.cli.main import main

raise SystemExit(main())
