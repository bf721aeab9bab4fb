"""Every generated table in README.md and docs/ equals what its results file says."""

from __future__ import annotations

import json
import re

import pytest

from tireforce.report.results_tables import (
    BLOCK,
    DOCUMENTS,
    RESULTS,
    ROOT,
    render,
    rewrite,
    stale_blocks,
)

#: documents whose measured figures are all generated (each holds at least one block)
MEASURED = (
    "README.md",
    "docs/evaluation.md",
    "docs/estimator.md",
    "docs/simulator.md",
    "docs/sofnn.md",
    "docs/io.md",
    "docs/fleet.md",
)
#: a speed or throughput figure typed by hand: a number with a unit only a measurement gives
SPEED_FIGURE = re.compile(r"\d\s*(µs|samples/s|frames/s|logs/s|cycles/s)")


def _outside_blocks(text: str) -> str:
    return BLOCK.sub("", text)


def test_every_document_of_docs_is_checked():
    docs = {f"docs/{p.name}" for p in (ROOT / "docs").glob("*.md")}
    assert docs <= set(DOCUMENTS) and "README.md" in DOCUMENTS
    assert set(MEASURED) <= set(DOCUMENTS)


@pytest.mark.parametrize("rel", MEASURED)
def test_measured_documents_have_generated_blocks(rel):
    assert BLOCK.search((ROOT / rel).read_text()), f"{rel} has no generated results block"


@pytest.mark.parametrize("rel", DOCUMENTS)
def test_document_tables_match_the_results_file(rel):
    path = ROOT / rel
    assert stale_blocks(path) == [], "run `make docs-tables` (or `make reproduce` / `make bench`)"
    assert rewrite(path.read_text()) == path.read_text()


#: figures with a speed unit that are no measurement: a goal ("≤ 50 µs", "≥ 100,000 samples/s")
#: or a resolution ("rounded to 1 µs")
NOT_MEASURED = re.compile(
    r"[≤≥<>]\s*[\d,.e]+\s*(?:µs|samples/s|frames/s|logs/s|cycles/s)|rounded to \d+\s*µs"
)


@pytest.mark.parametrize("rel", DOCUMENTS)
def test_no_speed_figure_is_typed_by_hand(rel):
    text = NOT_MEASURED.sub("", _outside_blocks((ROOT / rel).read_text()))
    hits = [m.group(0) for m in SPEED_FIGURE.finditer(text)]
    assert hits == [], f"{rel}: measured figures outside a results block: {hits}"


def _bump_first_number(body: str) -> str:
    digit = re.search(r"\d\.\d", body.split("\n", 1)[1])  # past the provenance line
    start = len(body.split("\n", 1)[0]) + 1 + digit.start()
    return body[:start] + str((int(body[start]) + 1) % 10) + body[start + 1 :]


@pytest.mark.parametrize("rel", ["README.md", "docs/simulator.md", "docs/estimator.md"])
def test_a_changed_number_is_caught(tmp_path, rel):
    text = (ROOT / rel).read_text()
    m = next(b for b in BLOCK.finditer(text) if re.search(r"\d\.\d", b.group(3)))
    body = m.group(3)
    bad = tmp_path / "doc.md"
    bad.write_text(text[: m.start(3)] + _bump_first_number(body) + text[m.end(3) :])
    assert stale_blocks(bad) != []
    assert render(m.group(1), m.group(2)) == body


def test_a_changed_results_file_is_caught(tmp_path):
    """The other way round: a benchmark value changed in the file makes the docs stale."""
    doc = json.loads((RESULTS / "bench.json").read_text())
    row = doc["modules"]["simulator"]["rows"][0]
    row["value"] = row["value"] * 1.5 + 1.0
    (tmp_path / "bench.json").write_text(json.dumps(doc))
    path = ROOT / "docs/simulator.md"
    assert any("bench:simulator" in s for s in stale_blocks(path, results_dir=tmp_path))


def test_bench_file_records_its_provenance():
    doc = json.loads((RESULTS / "bench.json").read_text())
    assert doc["format"] == "tireforce-bench"
    for name, entry in doc["modules"].items():
        assert re.fullmatch(r"[0-9a-f]{40}", entry["git"]["commit"]), name
        assert entry["created_utc"] and entry["wall_s"] > 0 and entry["rows"], name
        for key in ("cpu", "cpus", "python", "numba"):
            assert entry["machine"][key], (name, key)
        assert "env" in entry["config"], name


def test_a_missing_benchmark_is_named(tmp_path):
    doc = json.loads((RESULTS / "bench.json").read_text())
    doc["modules"].pop("fleet", None)
    (tmp_path / "bench.json").write_text(json.dumps(doc))
    with pytest.raises(KeyError, match="benchmarks.run fleet"):
        render("bench.json", "bench:fleet", tmp_path)
