"""The run log is never written through a symbolic link at its path (dangling or not): rigctl would write
wherever it points. The open fails with an error that names the path (the CLI's exit 2)."""

from __future__ import annotations

from pathlib import Path

import pytest

from rigctl.base.errors import RigctlError
from rigctl.runlog.writer import _open_log_file


def test_a_dangling_symlink_at_the_log_path_is_not_followed(tmp_path: Path) -> None:
    target = tmp_path / "elsewhere" / "owned.mcap"
    target.parent.mkdir()
    link = tmp_path / "logs" / "run.mcap"
    link.parent.mkdir()
    link.symlink_to(target)
    with pytest.raises(RigctlError, match=r"run\.mcap"):
        _open_log_file(link)
    assert not target.exists()


def test_a_symlink_to_an_existing_file_is_not_followed(tmp_path: Path) -> None:
    target = tmp_path / "precious.txt"
    target.write_text("keep")
    link = tmp_path / "run.mcap"
    link.symlink_to(target)
    with pytest.raises(RigctlError, match="symbolic link"):
        _open_log_file(link)
    assert target.read_text() == "keep"


def test_a_plain_path_is_created(tmp_path: Path) -> None:
    f = _open_log_file(tmp_path / "sub" / "run.mcap")
    f.write(b"x")
    f.close()
    assert (tmp_path / "sub" / "run.mcap").read_bytes() == b"x"
