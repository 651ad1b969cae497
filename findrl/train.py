"""``python -m findrl.train``: the command is :mod:`findrl.cli.train`."""

from findrl.cli.train import main

if __name__ == "__main__":
    main()
