"""``python -m findrl.corpus``: the command is :mod:`findrl.cli.corpus`."""

from findrl.cli.corpus import main

if __name__ == "__main__":
    raise SystemExit(main())
