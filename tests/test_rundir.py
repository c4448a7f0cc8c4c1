"""gama.rundir.atomic_write: a write that fails (or is interrupted) leaves the previous file, and no temporary."""

import pytest

from gama.rundir import atomic_write


def test_atomic_write_replaces_the_file(tmp_path):
    path = tmp_path / "results.json"
    path.write_text("old")
    atomic_write(path, lambda tmp: tmp.write_text("new"))
    assert path.read_text() == "new"
    assert [p.name for p in tmp_path.iterdir()] == ["results.json"]


@pytest.mark.parametrize("error", [KeyboardInterrupt, OSError])
def test_an_interrupted_write_keeps_the_old_file(tmp_path, error):
    path = tmp_path / "checkpoint.pt"
    path.write_text("old")

    def half_written(tmp):
        tmp.write_text("ne")
        raise error

    with pytest.raises(error):
        atomic_write(path, half_written)
    assert path.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["checkpoint.pt"]
