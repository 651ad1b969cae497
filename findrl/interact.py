"""``python -m findrl.interact``: the command is :mod:`findrl.cli.interact`."""

import signal

from findrl.cli.interact import main

if __name__ == "__main__":
    signal.signal(signal.SIGINT, signal.default_int_handler)  # Ctrl-C is a KeyboardInterrupt again
    main()
