"""The frame of every pipeline job: its output goes to the rule's log, its error too.

Snakemake points a user at a failed job's log. Everything the job prints lands there, and
so does its error: a bad input gives one line naming the file and what to do, which is
also printed to the job's stderr (the console, or the SLURM output file) and ends the job
with a non-zero exit; so does an operating-system error (a full disk, a read-only folder),
in the system's words with the file it names. A bug gives its full traceback in the log.
"""

from __future__ import annotations

import contextlib
import sys
import traceback
from collections.abc import Iterator
from pathlib import Path
from typing import TextIO

from bonus_her.common.errors import UserError, os_error_line


@contextlib.contextmanager
def logged_job(log_path: str | Path) -> Iterator[TextIO]:
    log_path = Path(log_path)
    failure = None
    try:
        log_path.parent.mkdir(parents=True, exist_ok=True)
        with open(log_path, "w") as log, contextlib.redirect_stderr(log), contextlib.redirect_stdout(log):
            try:
                yield log
            except UserError as error:
                failure = f"error: {error}"
                print(failure, file=log)
            except OSError as error:
                failure = f"error: {os_error_line(error)}"
                with contextlib.suppress(OSError):  # the log may be on the disk that is full
                    print(failure, file=log)
            except BaseException:
                traceback.print_exc(file=log)
                raise
    except OSError as error:  # opening the log, or flushing it on close, on a full or read-only disk
        failure = failure or f"error: {os_error_line(error)}"
    if failure is not None:
        print(f"bonus-her: {failure} (log: {log_path})", file=sys.stderr)
        raise SystemExit(1)
