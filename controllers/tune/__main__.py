"""``python -m controllers.tune``: runs :func:`controllers.tune.cli.main`."""

from controllers.tune.cli import main

if __name__ == "__main__":  # importing this module (the API reference does) runs nothing
    raise SystemExit(main())
