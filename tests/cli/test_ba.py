"""``jvtrack ba PROBLEM.txt --out F.json``: the contract fields, and a malformed file."""
import json
from pathlib import Path

import pytest

DUBROVNIK = (Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "bal" / "dubrovnik"
             / "dubrovnik-3-7-pre.txt")
CONTRACT = {"initial_cost", "final_cost", "iterations", "converged", "compile_seconds",
            "solve_seconds"}


def test_ba_writes_contract_fields(tmp_path, run_cli):
    if not DUBROVNIK.is_file():
        pytest.skip(f"BAL data {DUBROVNIK} absent (../shared/data/bal next to the repo)")
    out = tmp_path / "sub" / "ba.json"
    ran = run_cli("ba", DUBROVNIK, "--out", out)
    assert ran.status == 0, ran.err
    summary = json.loads(out.read_text())
    assert set(summary) == CONTRACT
    # 0.5 * SSE at the file's values: 19 observations at 12.06 px RMS (SOURCE.txt)
    assert summary["initial_cost"] == pytest.approx(0.5 * 38 * 12.06 ** 2, rel=1e-3)
    assert 0 <= summary["final_cost"] < 1e-3 * summary["initial_cost"]
    assert isinstance(summary["iterations"], int) and 1 <= summary["iterations"] <= 20
    assert summary["compile_seconds"] >= 0 and summary["solve_seconds"] > 0
    # 38 residuals, 48 parameters: the cost falls towards 0 without the gradient reaching tol
    assert summary["converged"] is False and summary["iterations"] == 20
    printed = ran.out
    assert "3 cameras, 7 points, 19 observations" in printed and "solving" in printed


def test_ba_malformed_file_is_named(tmp_path, run_cli):
    bad = tmp_path / "bad.txt"
    bad.write_text("1 1 1\n0 0 1.0\n" + "0.0\n" * 12)
    ran = run_cli("ba", bad, "--out", tmp_path / "x.json")
    assert ran.status == 2
    assert "bad.txt: line 2: observation 0 needs 4 values" in ran.err
    assert not (tmp_path / "x.json").exists()


def test_ba_options_are_checked(tmp_path, run_cli):
    ran = run_cli("ba", "p.txt", "--out", "x.json", "--loss", "l1")
    assert ran.status == 2 and "invalid choice: 'l1'" in ran.err
    ran = run_cli("ba", "p.txt", "--out", tmp_path / "x.json", "--maxiter", "0")
    assert ran.status == 2 and "--maxiter must be at least 1" in ran.err


def test_jvtrack_main_reports_bad_file(tmp_path, run_cli):
    bad = tmp_path / "bad.txt"
    bad.write_text("2 1\n")
    ran = run_cli("ba", bad, "--out", tmp_path / "x.json")
    assert ran.status == 2
    assert "jvtrack ba: error:" in ran.err
    assert "bad.txt: line 1: header must be three integers" in ran.err
