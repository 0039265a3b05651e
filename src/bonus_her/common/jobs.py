"""The frame of every pipeline job: its output goes to the rule's log, its error too.

Snakemake points a user at a failed job's log. Everything the job prints lands there, and
so does its error: a bad input gives one line naming the file and what to do, which is
also printed to the job's stderr (the console, or the SLURM output file) and ends the job
with a non-zero exit. A bug gives its full traceback in the log.
"""

from __future__ import annotations

import contextlib
import sys
import traceback
from collections.abc import Iterator
from pathlib import Path
from typing import TextIO

from bonus_her.common.errors import UserError


@contextlib.contextmanager
def logged_job(log_path: str | Path) -> Iterator[TextIO]:
    log_path = Path(log_path)
    log_path.parent.mkdir(parents=True, exist_ok=True)
    failure = None
    with open(log_path, "w") as log, contextlib.redirect_stderr(log), contextlib.redirect_stdout(log):
        try:
            yield log
        except UserError as error:
            failure = f"error: {error}"
            print(failure, file=log)
        except BaseException:
            traceback.print_exc(file=log)
            raise
    if failure is not None:
        print(f"bonus-her: {failure} (log: {log_path})", file=sys.stderr)
        raise SystemExit(1)
