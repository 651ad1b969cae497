from __future__ import annotations

from pathlib import Path

import pytest

from findrl.task import FindTask, load_task

#: The authors' published expert table; tests that read it skip when it is absent.
RULE_DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "find_rule_data.json"


@pytest.fixture(scope="session")
def study_task() -> FindTask:
    return load_task("find_study")


@pytest.fixture(scope="session")
def kitchen_task() -> FindTask:
    return load_task("kitchen")
