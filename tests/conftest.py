import os

import pytest

os.environ.setdefault("EXUDYN_NO_USER_SETTINGS", "1")
os.environ.setdefault("MPLBACKEND", "Agg")


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--long", action="store_true", help="also run the long cross-simulator checks")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if config.getoption("--long"):
        return
    skip = pytest.mark.skip(reason="long cross-simulator run: use --long (make test-long)")
    for item in items:
        if "long" in item.keywords:
            item.add_marker(skip)
