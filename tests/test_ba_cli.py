"""``jvtrack ba PROBLEM.txt --out F.json``: the contract fields, and a malformed file."""
import argparse
import json
from pathlib import Path

import pytest

from jvtrack.calibration import ba_cli
from jvtrack.calibration.bal import BALFormatError

DUBROVNIK = (Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "bal" / "dubrovnik"
             / "dubrovnik-3-7-pre.txt")
CONTRACT = {"initial_cost", "final_cost", "iterations", "compile_seconds", "solve_seconds"}


def _run(argv):
    parser = argparse.ArgumentParser(prog="jvtrack")
    ba_cli.register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.func(args)


def test_ba_writes_contract_fields(tmp_path, capsys):
    if not DUBROVNIK.is_file():
        pytest.skip(f"BAL data {DUBROVNIK} absent (../shared/data/bal next to the repo)")
    out = tmp_path / "sub" / "ba.json"
    assert _run(["ba", str(DUBROVNIK), "--out", str(out)]) == 0
    summary = json.loads(out.read_text())
    assert set(summary) == CONTRACT
    # 0.5 * SSE at the file's values: 19 observations at 12.06 px RMS (SOURCE.txt)
    assert summary["initial_cost"] == pytest.approx(0.5 * 38 * 12.06 ** 2, rel=1e-3)
    assert 0 <= summary["final_cost"] < 1e-3 * summary["initial_cost"]
    assert isinstance(summary["iterations"], int) and 1 <= summary["iterations"] <= 20
    assert summary["compile_seconds"] >= 0 and summary["solve_seconds"] > 0
    printed = capsys.readouterr().out
    assert "3 cameras, 7 points, 19 observations" in printed and "solving" in printed


def test_ba_malformed_file_is_named(tmp_path):
    bad = tmp_path / "bad.txt"
    bad.write_text("1 1 1\n0 0 1.0\n" + "0.0\n" * 12)
    with pytest.raises(BALFormatError, match=r"bad\.txt: line 2: observation 0 needs 4 values"):
        _run(["ba", str(bad), "--out", str(tmp_path / "x.json")])
    assert not (tmp_path / "x.json").exists()


def test_ba_options_are_checked(tmp_path):
    with pytest.raises(SystemExit):
        _run(["ba", "p.txt", "--out", "x.json", "--loss", "l1"])
    with pytest.raises(ValueError, match="--maxiter must be at least 1"):
        _run(["ba", "p.txt", "--out", str(tmp_path / "x.json"), "--maxiter", "0"])


def test_jvtrack_main_reports_bad_file(tmp_path, capsys):
    from jvtrack import cli

    bad = tmp_path / "bad.txt"
    bad.write_text("2 1\n")
    assert cli.main(["ba", str(bad), "--out", str(tmp_path / "x.json")]) == 2
    assert "bad.txt: line 1: header must be three integers" in capsys.readouterr().err
