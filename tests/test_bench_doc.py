"""The bench's document written again from an earlier run's figures (`--markdown-from`)."""
from __future__ import annotations

import subprocess
import sys

import pytest


@pytest.mark.parametrize("content, why", [("x", "not a bench.json (Expecting value"),
                                          ("{}", "not a bench.json of `make bench` (no figure 'master')")])
def test_the_document_from_a_file_that_is_no_bench_json_is_refused_in_one_line(tmp_path, content, why):
    src = tmp_path / "bench.json"
    src.write_text(content)
    out = tmp_path / "benchmarks.md"
    r = subprocess.run([sys.executable, "-m", "cosim.bench", "--markdown-from", str(src), "--out-md", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and why in r.stderr, r.stderr
    assert not out.exists()
