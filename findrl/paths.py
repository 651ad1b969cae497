"""Where findrl finds its Hydra configs."""

from __future__ import annotations

import os
from pathlib import Path

#: The repository's ``conf/`` folder (findrl is installed in editable mode); ``FINDRL_CONF``
#: overrides it, e.g. for a copy of the configs outside the checkout.
CONF_DIR: Path = Path(os.environ.get("FINDRL_CONF", Path(__file__).resolve().parents[1] / "conf"))
