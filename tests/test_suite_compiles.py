"""benchmarks/suite_compiles.py: a pytest run's compiles logged in every process it starts, and
the same program compiled in two processes reported as compiled again, one compiled once not."""
import subprocess
import sys
import textwrap
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "suite_compiles.py"

# a test file outside the repository (no conftest, no addopts): one program compiled in the
# pytest process and again in a Python process the test starts, and one compiled only there
SUITE = '''
import subprocess, sys
import jax, jax.numpy as jnp

PROGRAM = "import jax, jax.numpy as jnp; jax.jit(lambda x: jnp.sin(x) * 2.0)(jnp.ones(7))"


def test_twice():
    jax.jit(lambda x: jnp.sin(x) * 2.0)(jnp.ones(7))
    subprocess.run([sys.executable, "-c", PROGRAM + "; jax.jit(jnp.cos)(jnp.ones(3))"], check=True)
'''


def test_compiles_of_every_process_are_logged_and_repeats_found(tmp_path):
    suite = tmp_path / "test_tiny.py"
    suite.write_text(textwrap.dedent(SUITE))
    log = tmp_path / "log"
    done = subprocess.run([sys.executable, str(SCRIPT), "--log", str(log), "--", str(suite), "-q",
                           "-p", "no:xdist"], capture_output=True, text=True, cwd=tmp_path,
                          timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert len(list(log.glob("*.jsonl"))) == 2  # the pytest process and the one it started
    out = done.stdout
    assert "pytest exited 0" in out
    assert "compiled more than once" in out, out
    again = out.split("programs compiled again")[1].split("\n\n")[0]
    assert "jit__lambda" in again and "x2 in 2 processes" in again and "test_tiny.py" in again
    assert "jit_cos" not in again  # compiled once
    assert "jit_cos" in out.split("by module")[1]


def test_report_of_an_empty_folder_says_so(tmp_path):
    done = subprocess.run([sys.executable, str(SCRIPT), "--report", str(tmp_path)],
                          capture_output=True, text=True)
    assert done.returncode != 0 and "no compiles logged" in done.stderr
