"""Where findrl finds its Hydra configs.

In a checkout (an editable install) they are the repository's ``conf/``; an installed wheel
carries the same files inside the package, as ``findrl/conf/`` (the build copies them there:
``setup.py``), found through :mod:`importlib.resources`. ``FINDRL_CONF`` overrides both, e.g.
for a copy of the configs outside the checkout; an empty ``FINDRL_CONF`` counts as unset.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from importlib import resources
from pathlib import Path

#: The data shipped inside the package (``findrl/data/``): the measured perception error
#: profiles and the annotated ELD utterance sets (``eld_utterances_independent.tsv``, the test
#: set never tuned on; ``eld_utterances_dev.tsv``, to tune on; its ``README.md`` says how they
#: were made).
DATA_DIR: Path = Path(__file__).resolve().parent / "data"

#: The repository's ``conf/``, next to the package folder.
REPO_CONF: Path = Path(__file__).resolve().parents[1] / "conf"


def find_conf_dir(
    environ: Mapping[str, str] | None = None,
    *,
    repo_conf: Path = REPO_CONF,
    package: str = "findrl",
) -> Path:
    """The config folder: ``FINDRL_CONF``, else the checkout's ``conf/``, else the package's.

    Raises:
        FileNotFoundError: where none of them holds a ``config.yaml``.
    """
    env = (os.environ if environ is None else environ).get("FINDRL_CONF", "")
    if env:
        return Path(env)
    if (repo_conf / "config.yaml").is_file():
        return repo_conf
    packaged = resources.files(package) / "conf"
    # Hydra reads a folder: a wheel installs one (a zipped package would not be a Path)
    if isinstance(packaged, Path) and (packaged / "config.yaml").is_file():
        return packaged
    raise FileNotFoundError(
        f"findrl's configs: no config.yaml in {repo_conf} (a checkout) nor in the installed "
        f"package ({packaged}); set FINDRL_CONF to a folder of findrl's configs"
    )


#: The config folder of this process (see :func:`find_conf_dir`).
CONF_DIR: Path = find_conf_dir()
