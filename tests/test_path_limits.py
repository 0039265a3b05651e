"""The paths of a run's results against the system: a run whose files the system cannot name,
or whose results tree holds a folder that cannot be written, is refused in one line before
any job starts."""

from __future__ import annotations

import os
from pathlib import Path

from bonus_her.study.cells import Cell
from bonus_her.study.layout import (
    MAX_FILE_NAME,
    deepest_folder,
    path_limit_problem,
    system_path_limits,
    unwritable_folder,
)

CELLS = (Cell.parse("100:0:REF"), Cell.parse("90:-1000:NG"))


def test_the_deepest_folder_is_the_longest_cells_events_folder():
    """tensorboard/<cell>/seed<S> is one byte longer than cells/<cell>/seed<S>/eval."""
    results = Path("/r/results/x")
    assert deepest_folder(results, CELLS, (0, 4294967295)) == results / "tensorboard" / "P90_B-1000_NG" / "seed4294967295"
    assert len(str(deepest_folder(results, CELLS, (0,)))) == len(str(results / "cells" / "P90_B-1000_NG" / "seed0" / "eval")) + 1


def test_a_run_within_the_limits_passes():
    folder = Path("/work") / ("d" * 200) / "results" / "run"
    assert path_limit_problem(folder, name_max=255, path_max=4096) is None


def test_a_path_too_long_for_the_system_is_refused_in_one_line():
    folder = Path("/") / ("d" * 250) / ("e" * 250) / "results" / "run" / "cells" / "P100_B0_REF" / "seed0" / "eval"
    length = len(str(folder).encode())
    assert path_limit_problem(folder, name_max=255, path_max=600) == (
        f"the run's deepest results folder, {str(folder)[:40]}...{str(folder)[-40:]}, is {length} bytes long: with "
        f"the file names of up to {MAX_FILE_NAME} bytes written there it is beyond this system's limit of 600 "
        "bytes on a path; run from a shorter working directory, or choose a shorter run: name")
    # The limit holds a path's last byte: one byte shorter fits.
    assert path_limit_problem(folder, name_max=255, path_max=length + 1 + MAX_FILE_NAME + 1) is None
    assert path_limit_problem(folder, name_max=255, path_max=length + 1 + MAX_FILE_NAME) is not None


def test_a_folder_name_too_long_for_the_system_is_refused_in_one_line():
    folder = Path("/work") / ("n" * 300) / "cells"
    assert path_limit_problem(folder, name_max=255, path_max=4096) == (
        f"the results path names a folder of 300 bytes, {'n' * 40}..., beyond this system's limit of 255 bytes on a "
        "file name; run from a shorter working directory, or choose a shorter run: name")


def test_the_limits_are_the_systems_own_for_the_nearest_existing_folder(tmp_path):
    expected = (os.pathconf(tmp_path, "PC_NAME_MAX"), os.pathconf(tmp_path, "PC_PATH_MAX"))
    assert system_path_limits(tmp_path / "results" / "not" / "made" / "yet") == expected
    assert expected[0] >= 14 and expected[1] >= 256  # POSIX minimums


def test_the_longest_run_name_the_schema_allows_is_a_file_name_here(tmp_path):
    from bonus_her.study.preset import study_schema

    name_max, _ = system_path_limits(tmp_path)
    assert study_schema()["properties"]["run"]["maxLength"] == 100 <= name_max


def test_the_first_read_only_folder_of_a_results_tree_is_found(tmp_path):
    from pipeline_helpers import read_only

    results = tmp_path / "results" / "run"
    evaluations = results / "cells" / "P0_B1_B" / "seed0" / "eval"
    evaluations.mkdir(parents=True)
    (results / "cells" / "P100_B0_REF" / "seed0").mkdir(parents=True)
    assert unwritable_folder(results) is None
    with read_only(evaluations):
        assert unwritable_folder(results) == evaluations
    with read_only(results):
        assert unwritable_folder(results) == results
        assert unwritable_folder(results / "not" / "made") == results


def test_a_tree_not_made_yet_is_checked_at_its_nearest_folder(tmp_path):
    from pipeline_helpers import read_only

    assert unwritable_folder(tmp_path / "results" / "run") is None
    with read_only(tmp_path):
        assert unwritable_folder(tmp_path / "results" / "run") == tmp_path
