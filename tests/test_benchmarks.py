"""A smoke run of the benchmark command (``python benchmarks/run.py --quick``), so it cannot rot.

The full run (which writes benchmarks/RESULTS.md) is not part of CI. The checks here are
independent of the numbers being good: the report must hold every part's table, the Report's
residuals must agree with an independent evaluation, mrcal's intrinsics order (when mrcal is
installed) must agree with mrcal's own projection, and refine must match scipy's least squares.
"""
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RUN = ROOT / "benchmarks" / "run.py"


def test_quick_benchmark_run_writes_every_part(tmp_path):
    md, js = tmp_path / "r.md", tmp_path / "r.json"
    r = subprocess.run([sys.executable, str(RUN), "--quick", "--out", str(md), "--json", str(js)],
                       capture_output=True, text=True, timeout=240, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    text = md.read_text()
    for heading in ("## Machine", "## Targets", "## 1. Accuracy on the paper's cameras",
                    "## 2. Against mrcal", "## 3. Speed"):
        assert heading in text
    assert "(quick run: a smoke test, not the results)" in text
    res = json.loads(js.read_text())
    m = res["machine"]
    assert m["nproc"] >= 1 and m["python"] and m["numpy"]

    # part 1: every row converted or says why; the Report equals an independent evaluation
    rows = res["part1"]
    methods = {r["method"] for r in rows}
    assert methods == {"closed-form", "paper", "refine"}
    assert {r["direction"] for r in rows} == {"PH -> CV", "CV -> PH"}
    for row in rows:
        assert "error" in row or row["report_check"] is True
        if row["method"] == "refine":
            assert row["scipy"]["ratio"] <= 1.01
    # the paper's Table 5 case: refine is no worse than the paper's linear method
    sony = {r["method"]: r for r in rows if r["camera"] == "Sony A6000"
            and r["direction"] == "PH -> CV" and r["target"] == "opencv-5"}
    assert sony["refine"]["rms"] <= sony["paper"]["rms"] < sony["closed-form"]["rms"]

    # part 2: skipped with a reason, or mrcal's order verified by mrcal.project
    p2 = res["part2"]
    if "skipped" in p2:
        assert p2["skipped"] and "Skipped:" in text
    else:
        for row in p2["rows"]:
            assert row["order_check_px"] < 1e-6 and row["mrcal"]["order_check_px"] < 1e-6
            assert row["mrcal"]["rms"] > 0 and row["lsq"]["rms"] > 0

    # part 3: times measured (numbers are not judged in a smoke run)
    p3 = res["part3"]
    assert all(r["median_s"] > 0 for r in p3["in_process"])
    assert any(r["key"] == "help" and r.get("wall") for r in p3["cli"])
    b = p3["batch"]
    assert "skipped" in b or b.get("files_per_s", 0) > 0


def test_quick_mode_does_not_overwrite_the_committed_results(tmp_path):
    """--quick without --out prints the report instead of replacing benchmarks/RESULTS.md."""
    results = ROOT / "benchmarks" / "RESULTS.md"
    before = results.read_bytes() if results.exists() else None
    r = subprocess.run([sys.executable, str(RUN), "--quick", "--parts", "1"], capture_output=True,
                       text=True, timeout=240, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.startswith("# icpio benchmarks (quick run")
    after = results.read_bytes() if results.exists() else None
    assert before == after


def test_instruction_counts_repeat_exactly_and_see_an_import():
    """The start-up table's second view: the same command counts the same instructions twice
    (a load-free number), and an import more counts more."""
    import os
    import shutil

    import pytest

    if shutil.which("valgrind") is None:
        pytest.skip("valgrind is not installed (the benchmark then leaves the table out)")
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        import startup
    finally:
        sys.path.pop(0)
    env = dict(os.environ)
    bare = [sys.executable, "-c", "pass"]
    a, b = startup.instructions(bare, env), startup.instructions(bare, env)
    more = startup.instructions([sys.executable, "-c", "import json, decimal"], env)
    assert a == b and more > a * 1.01
