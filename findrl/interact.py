"""``python -m findrl.interact``: the command is :mod:`findrl.cli.interact`."""

import signal
import sys

if __name__ == "__main__":  # Ctrl-C while the imports load (seconds): no traceback, exit 130

    def _interrupted_at_start_up(signum: int, frame: object) -> None:
        sys.stderr.write("findrl.interact: interrupted\n")
        raise SystemExit(130)

    signal.signal(signal.SIGINT, _interrupted_at_start_up)

from findrl.cli.interact import main  # after the start-up handler

if __name__ == "__main__":
    signal.signal(signal.SIGINT, signal.default_int_handler)  # Ctrl-C is a KeyboardInterrupt again
    main()
