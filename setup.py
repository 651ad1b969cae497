"""setuptools hook: the wheel carries the repository's ``conf/`` as ``findrl/conf/``.

Everything else is in pyproject.toml. The configs stay at the top of the repository (Hydra's
and the README's layout); building a wheel copies every file under ``conf/`` into the build
tree's package, where :func:`findrl.paths.find_conf_dir` finds it through importlib.resources.
Editable installs skip the copy: they read the checkout's ``conf/`` itself.
"""

from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

CONF = Path(__file__).resolve().parent / "conf"


class BuildPyWithConf(build_py):
    """``build_py`` that also copies ``conf/**`` to ``<build_lib>/findrl/conf/``."""

    def run(self) -> None:
        super().run()
        if self.editable_mode:
            return
        target = Path(self.build_lib) / "findrl" / "conf"
        for src in sorted(p for p in CONF.rglob("*") if p.is_file() and p.suffix == ".yaml"):
            dst = target / src.relative_to(CONF)
            self.mkpath(str(dst.parent))
            self.copy_file(str(src), str(dst))


setup(cmdclass={"build_py": BuildPyWithConf})
