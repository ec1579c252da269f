"""A FIFO, a device or a folder named `.mcap`: `show`, `browse`, `index` and the reader say what it
is ("not a regular file: a FIFO"), never "not found", and never wait on it."""

from __future__ import annotations

import os
import threading
from collections.abc import Callable
from pathlib import Path

import pytest

from pipeline.cli import main
from pipeline.files import NotARegularFile
from pipeline.record.reader import read_episode

ANSWER_WITHIN_S = 20  # opening a FIFO for reading waits for a writer: for ever, here


def answered(call: Callable[[], object]) -> object:
    """What `call` returns or raises, failing the test if it has not answered in time (a thread
    blocked on a FIFO is left behind as a daemon)."""
    outcome: list[object] = []

    def run() -> None:
        try:
            outcome.append(call())
        except BaseException as error:  # handed back to the test
            outcome.append(error)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    thread.join(ANSWER_WITHIN_S)
    assert outcome, f"no answer in {ANSWER_WITHIN_S} s: it waits on the file"
    return outcome[0]


@pytest.fixture()
def fifo(tmp_path: Path) -> Path:
    path = tmp_path / "episode.mcap"
    os.mkfifo(path)
    return path


@pytest.fixture()
def zero(tmp_path: Path) -> Path:
    path = tmp_path / "zero.mcap"
    path.symlink_to("/dev/zero")  # reading it never ends
    return path


@pytest.mark.parametrize(("name", "kind"), [("fifo", "a FIFO"), ("zero", "a character device")])
def test_show_and_browse_say_what_the_file_is(request, tmp_path, capsys, name, kind) -> None:
    path = request.getfixturevalue(name)
    out = tmp_path / "out.rrd"
    for command in (["show", str(path)], ["browse", str(path), "--save", str(out)]):
        assert answered(lambda command=command: main(command)) == 2
        error = capsys.readouterr().err
        assert f"{path} is not a regular file: {kind}" in error and "not found" not in error
    assert not out.exists()


def test_index_names_a_fifo_in_the_folder(fifo: Path, capsys) -> None:
    assert answered(lambda: main(["index", str(fifo.parent)])) == 2
    error = capsys.readouterr().err
    assert f"cannot index {fifo}" in error and "is not a regular file: a FIFO" in error
    assert not (fifo.parent / "index.parquet").exists()


def test_the_reader_names_a_folder_and_a_missing_file(tmp_path: Path) -> None:
    folder = tmp_path / "folder.mcap"
    folder.mkdir()
    with pytest.raises(NotARegularFile, match=r"folder\.mcap is not a regular file: a folder"):
        read_episode(folder)
    with pytest.raises(FileNotFoundError, match=r"episode file .*missing\.mcap not found"):
        read_episode(tmp_path / "missing.mcap")
