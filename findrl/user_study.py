"""``python -m findrl.user_study``: the command is :mod:`findrl.cli.user_study`."""

from findrl.cli.user_study import main

if __name__ == "__main__":
    main()
