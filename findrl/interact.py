"""``python -m findrl.interact``: the command is :mod:`findrl.cli.interact`.

Run as a script it runs that module as ``__main__`` (``runpy``), so that its start-up Ctrl-C
handler, installed before its imports, covers this entry point too."""

import runpy

if __name__ == "__main__":
    runpy.run_module("findrl.cli.interact", run_name="__main__", alter_sys=True)
else:
    from findrl.cli.interact import main  # noqa: F401 - the shims' common face
