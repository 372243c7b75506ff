"""Every command checks each output by writing there before the work: a place a permission
check passes but no file can be created in (``/proc``, read-only even for root) is one line
naming the option, exit 2, before any input is read; the probes leave nothing behind."""
import os
from pathlib import Path

import pytest

from jvtrack.cli import outputs

FORBIDDEN = Path("/proc/jvtrack-forbidden")  # /proc takes no new files, root or not

pytestmark = pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux's /proc")

# (argv with {out} for the output, the option named); the inputs do not exist, so a command
# that read them before checking its output would fail on them instead.
COMMANDS = [
    (["demo", "--out", "{out}"], "--out"),
    (["track", "missing.mp4", "--box", "1,1,5,5", "--out", "{out}"], "--out"),
    (["eval", "missing", "--out", "{out}"], "--out"),
    (["sweep", "missing", "--param", "a=0.5", "--out", "{out}"], "--out"),
    (["ba", "missing.txt", "--out", "{out}.json"], "--out"),
    (["calibrate", "mono", "missing.jpg", "--out", "{out}.json"], "--out"),
    (["calibrate", "stereo", "--left", "l.jpg", "--right", "r.jpg", "--out", "{out}.json"],
     "--out"),
    (["calibrate", "stereo", "--left", "l.jpg", "--right", "r.jpg", "--out", "{tmp}/s.json",
      "--plot", "{out}.png"], "--plot"),
    (["calibrate", "stereo", "--left", "l.jpg", "--right", "r.jpg", "--out", "{tmp}/s.json",
      "--yaml", "{out}.yml"], "--yaml"),
    (["train-localizer", "--data", "missing", "--out", "{out}"], "--out"),
    (["stereo", "demo", "--out", "{out}"], "--out"),
    (["stereo", "register", "--calib", "c.json", "--left", "l.png", "--right", "r.png",
      "--out", "{out}.json"], "--out"),
    (["stereo", "track", "--calib", "c.json", "--left", "l", "--right", "r", "--out",
      "{out}.csv"], "--out"),
]


@pytest.mark.parametrize("argv, option", COMMANDS, ids=[" ".join(a[:2]) for a, _ in COMMANDS])
def test_unwritable_output_is_refused_before_the_work(tmp_path, run_cli, argv, option):
    argv = [a.format(out=FORBIDDEN, tmp=tmp_path) for a in argv]
    ran = run_cli(*argv)
    assert ran.status == 2 and "Traceback" not in ran.err, ran.err
    line, = ran.err.strip().splitlines()
    name = " ".join(argv[:2] if argv[0] in ("calibrate", "stereo") else argv[:1])
    assert line.startswith(f"jvtrack {name}: error: {option} {FORBIDDEN}"), line
    assert "cannot" in line
    assert ran.out == ""  # nothing was read nor tracked
    assert os.listdir(tmp_path) == []


def test_probes_leave_nothing_behind(tmp_path):
    assert outputs.check_folder(tmp_path / "a" / "b") == tmp_path / "a" / "b"
    assert outputs.check_file(tmp_path / "c" / "d.json") == tmp_path / "c" / "d.json"
    (tmp_path / "kept.json").write_text("mine")
    outputs.check_file(tmp_path / "kept.json")
    outputs.check_folder(tmp_path)
    assert sorted(os.listdir(tmp_path)) == ["kept.json"]
    assert (tmp_path / "kept.json").read_text() == "mine"


def test_existing_unwritable_file_and_folder_are_named():
    with pytest.raises(ValueError, match="--out /proc/version: cannot overwrite this file"):
        outputs.check_file("/proc/version")
    with pytest.raises(ValueError, match=r"--out /proc: cannot write in /proc"):
        outputs.check_folder("/proc")
