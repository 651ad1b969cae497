"""``python -m findrl.train_da_classifier``: the command is
:mod:`findrl.cli.train_da_classifier`."""

from findrl.cli.train_da_classifier import main

if __name__ == "__main__":
    main()
