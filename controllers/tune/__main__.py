"""``python -m controllers.tune``: runs :func:`controllers.tune.cli.main`."""

from controllers.tune.cli import main

raise SystemExit(main())
