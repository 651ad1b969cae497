"""``python -m findrl.train_simulator``: the command is :mod:`findrl.cli.train_simulator`."""

from findrl.cli.train_simulator import main

if __name__ == "__main__":
    main()
