"""The frame of every pipeline job: one line for a bad input or a system error, in the job's
log and on its stderr, a non-zero exit; a bug keeps its traceback."""

from __future__ import annotations

import errno

import pytest

from bonus_her.common.errors import UserError
from bonus_her.common.jobs import logged_job


def _run(log, error: BaseException) -> None:
    with logged_job(log):
        print("working")
        raise error


@pytest.mark.parametrize("error, line", [
    (UserError("run.json of cell 0:+1:B seed 0 is damaged"), "error: run.json of cell 0:+1:B seed 0 is damaged"),
    (OSError(errno.ENOSPC, "No space left on device", "/results/quick/model.safetensors"),
     "error: cannot use '/results/quick/model.safetensors': No space left on device"),
    (PermissionError(errno.EACCES, "Permission denied", "/results/quick"),
     "error: cannot use '/results/quick': Permission denied"),
])
def test_a_bad_input_or_a_system_error_is_one_line_in_the_log_and_on_stderr(tmp_path, capsys, error, line) -> None:
    log = tmp_path / "logs" / "job.log"
    with pytest.raises(SystemExit) as stop:
        _run(log, error)
    assert stop.value.code == 1
    assert log.read_text().splitlines() == ["working", line]
    assert capsys.readouterr().err == f"bonus-her: {line} (log: {log})\n"


def test_a_bug_keeps_its_traceback_in_the_log(tmp_path, capsys) -> None:
    log = tmp_path / "job.log"
    with pytest.raises(ZeroDivisionError):
        _run(log, ZeroDivisionError("division by zero"))
    text = log.read_text()
    assert "Traceback (most recent call last)" in text and text.rstrip().endswith("ZeroDivisionError: division by zero")


def test_a_log_that_cannot_be_written_still_gives_one_line(tmp_path, capsys) -> None:
    blocked = tmp_path / "file"
    blocked.write_text("")
    with pytest.raises(SystemExit):
        with logged_job(blocked / "job.log"):
            pass
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"bonus-her: error: cannot use {str(blocked)!r}: ")
