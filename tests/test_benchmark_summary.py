"""RESULTS.md's summary is what the JSON under benchmarks/results/ gives, and a benchmark's
new JSON changes it without touching the text around it."""

import json
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"


@pytest.fixture(scope="module")
def summary():
    sys.path.insert(0, str(BENCH))
    try:
        import summary as module
    finally:
        sys.path.remove(str(BENCH))
    return module


def test_results_md_summary_is_up_to_date(summary):
    text = summary.RESULTS_MD.read_text()
    assert summary.BEGIN in text and summary.END in text
    assert summary.render(text, summary.table(summary.load())) == text, (
        "RESULTS.md's summary is stale: run python benchmarks/summary.py"
    )


def test_every_result_file_has_a_headline(summary):
    results = summary.load()
    assert len(results) > 10  # the test would prove nothing on an empty folder
    for path, payload in results:
        assert payload["benchmark_name"] in summary.HEADLINES, path.name
    for name in summary.SUPERSEDED:
        assert (summary.RESULTS_DIR / name).exists(), f"SUPERSEDED names a missing file: {name}"


def test_a_new_result_updates_only_the_summary(summary, tmp_path):
    results = tmp_path / "results"
    results.mkdir()
    run = {
        "machine": "Test CPU, 2 cores",
        "card": "NVIDIA H100 80GB HBM3",
        "date": "2026-12-17",
        "command": "python benchmarks/bench_xmeans.py --sizes 1000",
        "runs": [
            {
                "n": 1000,
                "d": 16,
                "true_k": 8,
                "jax": {"wall_s": 0.02, "k": 8},
                "pyclustering": {"wall_s": 0.05, "k": 8},
            }  # fmt: skip
        ],
    }
    (results / "bench_xmeans-2026-12-17-h100.json").write_text(json.dumps(run))
    md = tmp_path / "RESULTS.md"
    md.write_text("# Benchmark results\n\nintro\n\n## Findings\n\nkept as written\n")
    summary.update(md, results)
    first = md.read_text()
    assert "intro" in first and "kept as written" in first
    row = next(line for line in first.splitlines() if line.startswith("| X-means"))
    assert "| 0.020 | pyclustering (C++): 0.050 | 2.50x | NVIDIA H100 80GB HBM3 |" in row
    summary.update(md, results)
    assert md.read_text() == first  # regenerating is idempotent
