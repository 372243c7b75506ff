"""``run_cli``: the ``jvtrack`` command line run in-process, its status and printed text."""
from typing import NamedTuple

import pytest

from jvtrack import cli


class Ran(NamedTuple):
    status: int  # exit status (argparse's SystemExit code included)
    out: str  # stdout
    err: str  # stderr


@pytest.fixture
def run_cli(capsys):
    """``run_cli("track", path, "--box", "1,2,3,4") -> Ran``; arguments are str()-ed."""

    def run(*argv) -> Ran:
        try:
            status = cli.main(argv=[str(a) for a in argv])
        except SystemExit as exit_:
            status = exit_.code
        out, err = capsys.readouterr()
        return Ran(status, out, err)

    return run


@pytest.fixture
def bars_at_once(monkeypatch):
    """Progress bars shown from their start (they wait half a second otherwise), so a test can
    read them on stderr."""
    monkeypatch.setattr(cli.progress, "DELAY", 0.0)
