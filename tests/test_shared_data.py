"""The shared-data rule: $JVTRACK_DATA first, else shared/data in the first folder upwards."""
from pathlib import Path

import pytest

from jvtrack import shared_data


def test_environment_variable_wins(tmp_path, monkeypatch):
    data = tmp_path / "elsewhere"
    (data / "tracking").mkdir(parents=True)
    monkeypatch.setenv(shared_data.ENV, str(data))
    assert shared_data.find() == data
    assert shared_data.path("tracking") == data / "tracking"
    with pytest.raises(FileNotFoundError, match="not in the shared data"):
        shared_data.path("train")


def test_unset_variable_searches_upwards_from_the_working_folder(tmp_path, monkeypatch):
    (tmp_path / "shared" / "data").mkdir(parents=True)
    deep = tmp_path / "clone" / "notebooks"
    deep.mkdir(parents=True)
    monkeypatch.delenv(shared_data.ENV, raising=False)
    monkeypatch.chdir(deep)
    assert shared_data.find() == tmp_path / "shared" / "data"


def test_a_variable_naming_no_folder_is_an_error(tmp_path, monkeypatch):
    monkeypatch.setenv(shared_data.ENV, str(tmp_path / "missing"))
    assert shared_data.find() is None
    with pytest.raises(FileNotFoundError, match="JVTRACK_DATA"):
        shared_data.path("tracking")


def test_found_from_the_checkout():
    """From this checkout (CI lays ../shared beside it) the rule finds the real data."""
    found = shared_data.find()
    if found is None:
        pytest.skip("no shared data beside this checkout")
    assert found.name == "data" and Path(found).is_dir()
