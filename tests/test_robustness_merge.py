"""benchmarks/robustness.py --merge: runs of one method measured apart, read as one."""
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from jvtrack import evaluation

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"
sys.path.insert(0, str(BENCHMARKS))  # the benchmarks import each other by name, as scripts do
import robustness as benchmark  # noqa: E402

sys.path.remove(str(BENCHMARKS))

TRUTH = np.tile(np.array([[10.0, 10.0, 20.0, 20.0]]), (5, 1))


def _run(path, methods):
    """A --json file of one sequence: each method's OPE of boxes shifted by its shift (px)."""
    entry = {"groups": [], "part": "tuning"}
    for method, shift in methods.items():
        metrics = evaluation.sequence_metrics(TRUTH + [shift, 0, 0, 0], TRUTH)
        entry[method] = {"OPE": evaluation.metrics_to_dict(metrics)}
    path.write_text(json.dumps({"run": {}, "results": {"sequences": {"Seq": entry}}}))
    return str(path)


def test_a_later_file_replaces_a_method_only_when_asked(tmp_path):
    first = _run(tmp_path / "first.json", {"color": 8.0, "MIL": 2.0})
    again = _run(tmp_path / "again.json", {"color": 0.0})
    with pytest.raises(ValueError, match="color OPE is also in"):
        benchmark.load_runs([first, again])
    done, _, methods, _, _ = benchmark.load_runs([first, again], replace=True)
    assert methods == ["color", "MIL"]
    exact = float(evaluation.sequence_metrics(TRUTH, TRUTH).auc)
    assert float(done["Seq"]["color"]["OPE"].auc) == pytest.approx(exact)  # the later file's
    assert float(done["Seq"]["MIL"]["OPE"].auc) < exact  # kept from the first file
    done, *_ = benchmark.load_runs([again, first], replace=True)
    assert float(done["Seq"]["color"]["OPE"].auc) < exact  # the last file wins
