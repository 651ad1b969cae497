"""``python -m findrl.interact``: the command is :mod:`findrl.cli.interact`."""

import signal
import sys

if __name__ == "__main__":  # Ctrl-C while the imports load (seconds): no traceback, exit 130

    def _interrupted_at_start_up(signum: int, frame: object) -> None:
        sys.stderr.write("findrl.interact: interrupted\n")
        raise SystemExit(130)

    # findrl.cli.entry.hydra_entry puts Ctrl-C back to KeyboardInterrupt once the config is
    # composed (Hydra's composing, after the imports, is start-up too)
    _interrupted_at_start_up.findrl_start_up = True  # type: ignore[attr-defined]
    signal.signal(signal.SIGINT, _interrupted_at_start_up)

from findrl.cli.interact import main  # after the start-up handler

if __name__ == "__main__":
    main()
