"""Every generated table in README.md and docs/ equals what its results file says."""

from __future__ import annotations

import re

import pytest

from tireforce.report.results_tables import BLOCK, DOCUMENTS, ROOT, render, stale_blocks


@pytest.mark.parametrize("rel", DOCUMENTS)
def test_document_tables_match_the_results_file(rel):
    path = ROOT / rel
    assert BLOCK.search(path.read_text()), f"{rel} has no generated results block"
    assert stale_blocks(path) == [], "run `make docs-tables` (or `make reproduce`)"


def test_a_changed_number_is_caught(tmp_path):
    text = (ROOT / "README.md").read_text()
    m = next(b for b in BLOCK.finditer(text) if re.search(r"\d\.\d\d", b.group(3)))
    body = m.group(3)
    digit = re.search(r"\d\.\d\d", body)
    changed = (
        body[: digit.start()] + str((int(body[digit.start()]) + 1) % 10) + body[digit.start() + 1 :]
    )
    bad = tmp_path / "README.md"
    bad.write_text(text[: m.start(3)] + changed + text[m.end(3) :])
    assert stale_blocks(bad) != []
    assert render(m.group(1), m.group(2)) == body
