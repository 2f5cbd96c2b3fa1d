"""`python -m backend.cli ...`: the `antrum` command without its script (the test harness and a
benchmark's baseline checkout start the server this way)."""

from backend.cli.main import main

raise SystemExit(main())
