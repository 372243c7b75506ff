"""The entry point: a checkout folder named jvtrack in the current folder, and the README's
command outputs kept out of git."""
import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import jvtrack
from jvtrack import cli

REPO = Path(__file__).resolve().parents[2]


def _python(args, cwd):
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["JAX_PLATFORMS"] = "cpu"
    return subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True, timeout=120)


def test_checkout_named_jvtrack_beside_the_current_folder(tmp_path):
    """From the folder holding a checkout named jvtrack, Python finds the checkout before the
    installed package: the checkout's root ``__init__.py`` then stands in for the package
    (without it, an empty namespace package without ``jvtrack.track``)."""
    (tmp_path / "jvtrack").symlink_to(REPO, target_is_directory=True)
    ran = _python([sys.executable, "-c", "import jvtrack, jvtrack.kernels.boxes as b; "
                   "print(jvtrack.track.__module__, jvtrack.__version__, b.__file__)"], tmp_path)
    assert ran.returncode == 0, ran.stderr
    module, version, boxes_file = ran.stdout.split()
    assert (module, version) == ("jvtrack.api", jvtrack.__version__)
    assert Path(boxes_file) == tmp_path / "jvtrack" / "kernels" / "boxes.py"
    ran = _python([sys.executable, "-m", "jvtrack.cli", "--version"], tmp_path)
    assert ran.returncode == 0 and ran.stdout.startswith("jvtrack "), ran.stderr


def _readme_commands():
    """The ``jvtrack ...`` command lines of the README's shell blocks (continuations joined)."""
    text = (REPO / "README.md").read_text()
    blocks = re.findall(r"```bash\n(.*?)```", text, re.S)
    joined = "\n".join(blocks).replace("\\\n", " ")
    lines = [line.split("#")[0].strip() for line in joined.splitlines()]
    return [shlex.split(line) for line in lines if line.startswith("jvtrack ")]


def test_readme_command_outputs_are_git_ignored():
    if not (REPO / ".git").exists() or shutil.which("git") is None:
        pytest.skip("not a git checkout")
    parser = cli.build_parser()
    paths = []
    for argv in _readme_commands():
        try:
            args = parser.parse_args(cli._join_number_lists(argv[1:]))
        except SystemExit:
            pytest.fail(f"README command does not parse: {' '.join(argv)}")
        for option in ("plot", "yaml"):
            if getattr(args, option, None):
                paths.append(getattr(args, option))
        out = getattr(args, "out", None)
        if out:  # a folder for demo/track/eval/sweep (a file inside it is what gets written)
            folder = args.command in ("demo", "track", "eval", "sweep")
            paths.append(f"{out}/x" if folder else out)
    assert len(paths) >= 8
    for path in paths:
        ran = subprocess.run(["git", "check-ignore", "-q", path], cwd=REPO)
        assert ran.returncode == 0, f"{path} (written by a README command) is not in .gitignore"


def test_box_values_may_start_with_a_minus():
    assert cli._join_number_lists(["track", "v.mp4", "--box", "-20,-20,30,30", "--no-video"]) == [
        "track", "v.mp4", "--box=-20,-20,30,30", "--no-video"]
    assert cli._join_number_lists(["track", "--box", "1,2,3,4"]) == ["track", "--box", "1,2,3,4"]


@pytest.mark.parametrize("flag, value", [("--steps", "0"), ("--batch", "0"),
                                         ("--per-frame", "0"), ("--learning-rate", "0")])
def test_train_localizer_errors_name_the_flag(tmp_path, run_cli, flag, value):
    ran = run_cli("train-localizer", "--data", tmp_path, "--out", tmp_path / "o", flag, value)
    assert ran.status == 2 and "Traceback" not in ran.err
    line, = ran.err.strip().splitlines()
    assert line.startswith(f"jvtrack train-localizer: error: {flag} must be"), line
    assert "TrainSettings" not in line and not (tmp_path / "o").exists()
