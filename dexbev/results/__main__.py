"""`python -m dexbev.results <results.duckdb> [...]`: the success grid (``dexbev.results.main``)."""

from dexbev.results import main

raise SystemExit(main())
