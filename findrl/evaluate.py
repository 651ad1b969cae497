"""``python -m findrl.evaluate``: the command is :mod:`findrl.cli.evaluate`."""

from findrl.cli.evaluate import main

if __name__ == "__main__":
    main()
