"""Atomic folder writes: replaced whole, only over a folder of the same kind, nothing left on failure."""

import os
import stat

import pytest

from brdfx.errors import BrdfxError
from brdfx.fileio import write_folder

MARKER = "made-by-us.json"


def build(content):
    def write(tmp):
        (tmp / MARKER).write_text("{}")
        (tmp / "a.txt").write_text(content)
        return content
    return write


def test_write_folder_replaces_its_own_kind_whole(tmp_path):
    out = tmp_path / "s"
    assert write_folder(out, build("one"), marker=MARKER, what="ours") == "one"
    (out / "stale.txt").write_text("old")
    write_folder(out, build("two"), marker=MARKER, what="ours")
    assert sorted(p.name for p in out.iterdir()) == ["a.txt", MARKER] and (out / "a.txt").read_text() == "two"
    assert [p.name for p in tmp_path.iterdir()] == ["s"]  # no temp folders left behind
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE(out.stat().st_mode) == 0o777 & ~mask


def test_a_failing_build_leaves_the_old_folder(tmp_path):
    out = tmp_path / "s"
    write_folder(out, build("two"), marker=MARKER, what="ours")

    def failing(tmp):
        (tmp / "partial.txt").write_text("x")
        raise RuntimeError("boom")

    with pytest.raises(RuntimeError):
        write_folder(out, failing, marker=MARKER, what="ours")
    assert (out / "a.txt").read_text() == "two" and [p.name for p in tmp_path.iterdir()] == ["s"]


def test_foreign_folders_files_and_symlinks_are_refused(tmp_path):
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "keep.txt").write_text("mine")
    a_file = tmp_path / "file"
    a_file.write_text("mine")
    link = tmp_path / "link"
    link.symlink_to(tmp_path / "s", target_is_directory=True)
    for target in (foreign, a_file, link):
        with pytest.raises(BrdfxError, match="exists and is not ours; refusing"):
            write_folder(target, build("three"), marker=MARKER, what="ours")
    assert (foreign / "keep.txt").read_text() == "mine" and a_file.read_text() == "mine"
    empty = tmp_path / "empty"
    empty.mkdir()
    write_folder(empty, build("four"), marker=MARKER, what="ours")
    assert (empty / "a.txt").read_text() == "four"
