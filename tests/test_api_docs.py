"""Every module docs/api.md documents (its ``::: module`` lines) lies where the docs say, and imports from there
where its extra is installed."""

from __future__ import annotations

import importlib
import importlib.util
import re
from pathlib import Path

import pytest

API = Path(__file__).resolve().parents[1] / "docs" / "api.md"
DOCUMENTED = re.findall(r"^::: ([\w.]+)$", API.read_text(), re.M)


def test_the_api_page_documents_modules():
    assert len(DOCUMENTED) >= 10 and len(set(DOCUMENTED)) == len(DOCUMENTED)


@pytest.mark.parametrize("name", DOCUMENTED)
def test_each_documented_module_imports_from_where_the_docs_say(name):
    assert importlib.util.find_spec(name) is not None, f"docs/api.md documents {name}, which does not exist"
    try:
        module = importlib.import_module(name)
    except ModuleNotFoundError as err:
        if err.name is None or err.name.split(".")[0] == "masp":
            raise
        pytest.skip(f"{name} needs {err.name}, an extra this venv lacks")
    assert module.__name__ == name and module.__doc__
