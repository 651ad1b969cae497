"""``python -m findrl.evaluate_perception``: the command is
:mod:`findrl.cli.evaluate_perception`."""

from findrl.cli.evaluate_perception import main

if __name__ == "__main__":
    raise SystemExit(main())
