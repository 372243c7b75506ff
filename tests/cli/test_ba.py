"""``jvtrack ba PROBLEM.txt --out F.json``: the contract fields (from a .bz2 file), the
iteration-cap and under-determined warnings, and bad input: status 2, one line, no output."""
import bz2
import gzip
import json
from pathlib import Path

import jax
import numpy as np
import pytest

from jvtrack import cli
from jvtrack.calibration.bal import bal_residuals, load_bal

CONTRACT = {"initial_cost", "final_cost", "iterations", "converged", "compile_seconds",
            "solve_seconds"}


@pytest.fixture
def dubrovnik(shared_data) -> Path:
    return shared_data("bal", "dubrovnik", "dubrovnik-3-7-pre.txt")


def _write_bal(path, problem):
    """A BAL text file of ``problem`` (numbers written with repr: read back exactly)."""
    lines = [f"{len(problem.cameras)} {len(problem.points)} {len(problem.obs)}"]
    lines += [f"{c} {p} {x!r} {y!r}" for c, p, (x, y) in
              zip(problem.cam_idx, problem.pt_idx, problem.obs.tolist())]
    values = np.concatenate([problem.cameras.ravel(), problem.points.ravel()]).tolist()
    lines += [repr(v) for v in values]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_ba_writes_contract_fields(tmp_path, run_cli, dubrovnik):
    compressed = tmp_path / "dubrovnik-3-7-pre.txt.bz2"  # as BAL problems are distributed
    compressed.write_bytes(bz2.compress(dubrovnik.read_bytes()))
    out = tmp_path / "sub" / "ba.json"
    ran = run_cli("ba", compressed, "--out", out, "--maxiter", "20")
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
    assert "warning: stopped at the iteration cap (--maxiter 20)" in ran.err
    assert "warning: under-determined problem: 38 residuals for 48 parameters" in ran.err
    assert "bundle adjustment" in ran.err  # the stage and elapsed time while it runs


def test_ba_converged_says_nothing_of_the_cap(tmp_path, run_cli, dubrovnik):
    """Observations moved onto the projections of the initial values: LM stops at once, on
    its tolerance (same shapes as the test above: the compiled solve is reused)."""
    problem = load_bal(dubrovnik)
    with jax.enable_x64(True):
        r = np.asarray(bal_residuals(problem.cameras, problem.points, problem.cam_idx,
                                     problem.pt_idx, problem.obs))
    exact = _write_bal(tmp_path / "exact.txt", problem._replace(obs=problem.obs + r))
    ran = run_cli("ba", exact, "--out", tmp_path / "ba.json", "--maxiter", "20")
    assert ran.status == 0, ran.err
    summary = json.loads((tmp_path / "ba.json").read_text())
    assert summary["converged"] is True and summary["iterations"] < 20
    assert "iteration cap" not in ran.err and "under-determined" in ran.err


def test_ba_reads_gzip_too(tmp_path, dubrovnik):
    packed = tmp_path / "p.txt.gz"
    packed.write_bytes(gzip.compress(dubrovnik.read_bytes()))
    for a, b in zip(load_bal(packed), load_bal(dubrovnik)):
        np.testing.assert_array_equal(a, b)


def test_ba_warns_on_one_camera_one_point(capsys, shared_data):
    one = shared_data("bal", "dubrovnik", "dubrovnik-1-1-pre.txt")
    cli.ba._warn_underdetermined(load_bal(one))  # what ba prints before it solves
    err = capsys.readouterr().err
    assert "warning: under-determined problem: 2 residuals for 12 parameters" in err
    assert "warning: 1 of 1 points are seen from fewer than two cameras" in err


def test_ba_bad_compressed_file_is_named(tmp_path, run_cli):
    bad = tmp_path / "broken.txt.bz2"
    bad.write_bytes(b"BZh9" + b"\x00" * 40)
    ran = run_cli("ba", bad, "--out", tmp_path / "x.json")
    assert ran.status == 2 and "Traceback" not in ran.err
    assert ran.err.startswith("jvtrack ba: error: ") and len(ran.err.strip().splitlines()) == 1
    assert "broken.txt.bz2: cannot read this bzip2 file as BAL text" in ran.err
    assert not (tmp_path / "x.json").exists()


def test_ba_out_is_a_folder_checked_before_the_solve(tmp_path, run_cli):
    (tmp_path / "ba.json").mkdir()
    ran = run_cli("ba", tmp_path / "missing.txt", "--out", tmp_path / "ba.json")
    assert ran.status == 2 and "Traceback" not in ran.err
    assert ran.err == f"jvtrack ba: error: --out {tmp_path / 'ba.json'}: is a folder; --out " \
                      "names a file\n"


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
