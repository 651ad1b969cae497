"""``python -m findrl.calibrate_errors``: the command is :mod:`findrl.cli.calibrate_errors`."""

from findrl.cli.calibrate_errors import main

if __name__ == "__main__":
    main()
