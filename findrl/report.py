"""``python -m findrl.report``: the command is :mod:`findrl.cli.report`."""

from findrl.cli.report import main

if __name__ == "__main__":
    raise SystemExit(main())
