"""The library's SHREC07 class table against the class list of the Princeton README shipped with
the data (PSB_README.txt: "1 - 20 Human", ..., "(261 - 280) Spring (excluded ...)")."""

from __future__ import annotations

import re

import pytest

from spectralpose.batch.items import SHREC07_CLASS_SIZE, SHREC07_CLASSES, shrec07_class
from tests.conftest import require_data

pytestmark = pytest.mark.realdata


def test_class_names_match_the_princeton_readme() -> None:
    root = require_data("psb_shrec07/PSB_README.txt")
    text = (root / "psb_shrec07" / "PSB_README.txt").read_text(encoding="utf-8", errors="replace")
    rows = re.findall(r"^\s*\(?\s*(\d+)\s*-\s*(\d+)\s*\)?\s+([A-Za-z]+)", text, flags=re.M)
    table = {int(a): (int(b), name.lower()) for a, b, name in rows}
    assert len(table) == len(SHREC07_CLASSES) == 20
    for c, name in enumerate(SHREC07_CLASSES):
        first = c * SHREC07_CLASS_SIZE + 1
        assert table[first] == (first + SHREC07_CLASS_SIZE - 1, name), (first, table[first])
        assert shrec07_class(first) == shrec07_class(first + SHREC07_CLASS_SIZE - 1) == name
    # the models of the development subset (README.md of the data): families named alike
    manifest = (root / "psb_shrec07" / "README.md").read_text(encoding="utf-8")
    models = re.findall(r"\| off/(\d+)\.off \| shrec07-(\w+) \|", manifest)
    assert len(models) == 30
    for number, family in models:
        assert shrec07_class(int(number)) == family
