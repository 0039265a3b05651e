"""`bonus-her status` says what the pipeline's command would do, on a results tree made here."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import yaml

from bonus_her import cli
from bonus_her.study.layout import CURVE, EVALUATION, MODEL, SUMMARY, TIMING, cell_path, results_dir
from bonus_her.study.preset import read_study

REPO = Path(__file__).resolve().parents[1]


def a_finished_run(root: Path, training_change: dict | None = None, **config_change) -> Path:
    """The workflow's config.yaml, a config file of run `mine` (the tiny preset renamed), and
    every one of its trainings finished and evaluated with the settings of that file
    changed by `training_change` (the files status looks at; their contents are not checked
    here beyond train.json)."""
    shutil.copy(REPO / "config.yaml", root / "config.yaml")
    config = {**yaml.safe_load((REPO / "config" / "tiny.yaml").read_text()), "run": "mine"}
    configfile = root / "mine.yaml"
    configfile.write_text(yaml.safe_dump({**config, **config_change}))
    study = read_study(root, [configfile])
    used = {**study.training.to_dict(), **(training_change or {})}
    results = root / results_dir(study.run)
    for cell in study.cells:
        for seed in study.train_seeds:
            for pattern in (MODEL, CURVE, TIMING):
                path = cell_path(results, pattern, cell, seed)
                path.parent.mkdir(parents=True, exist_ok=True)
                path.write_text("")
            cell_path(results, SUMMARY, cell, seed).write_text(json.dumps({"seconds": 8.0, "episodes": 16,
                                                                           "config": used}))
            for test_seed in study.test_seeds:
                evaluation = cell_path(results, EVALUATION, cell, seed, test_seed=test_seed)
                evaluation.parent.mkdir(exist_ok=True)
                evaluation.write_text("{}")
    return configfile


def status(capsys, root: Path, *args: str) -> tuple[int, list[str], str]:
    code = cli.main(["status", "--root", str(root), *args])
    captured = capsys.readouterr()
    return code, captured.out.splitlines(), captured.err


def test_a_finished_run_says_so(tmp_path, capsys):
    configfile = a_finished_run(tmp_path)
    code, out, err = status(capsys, tmp_path, "--configfile", str(configfile))
    assert code == 0 and not err, err
    assert out[-2:] == ["3 finished, 0 trained, 0 in progress, 0 pending, 0 incomplete of 3 trainings",
                        "every training is finished and evaluated; the snakemake command builds the tables and report; "
                        "next: .venv/bin/snakemake --cores 1 --configfile mine.yaml"]


def test_changed_settings_say_that_the_pipeline_stops_and_how_to_go_on(tmp_path, capsys):
    configfile = a_finished_run(tmp_path, training_change={"polyak": 0.9})
    code, out, err = status(capsys, tmp_path, "--configfile", str(configfile))
    assert code == 0 and not err, err
    assert all(line.endswith("seed 0    other settings  (train.json: trained with other settings)") for line in out[:3])
    assert out[3] == ("0 finished, 0 trained, 0 in progress, 0 pending, 0 incomplete, 3 with other settings "
                      "of 3 trainings")
    # The line the Snakefile stops with, word for word.
    assert out[4] == ("snakemake would stop: results/mine holds 3 finished trainings with other settings "
                      "(polyak 0.9 -> 0.95); to keep them, give this config another run: name; to replace them, "
                      "add --config replace_finished=true --forcerun results/mine/cells/P0_B1_B/seed0/model.safetensors "
                      "results/mine/cells/P100_B0_REF/seed0/model.safetensors "
                      "results/mine/cells/P50_B-1_B/seed0/model.safetensors")


def test_with_replace_finished_the_trainings_with_other_settings_are_the_time_left(tmp_path, capsys):
    configfile = a_finished_run(tmp_path, training_change={"polyak": 0.9}, replace_finished=True)
    code, out, err = status(capsys, tmp_path, "--configfile", str(configfile))
    assert code == 0 and not err, err
    assert out[4] == ("time left: about 0.2 core-minutes of training (0.00 h on 1 core; 4.1 episodes per core-second: "
                      "bench/throughput.py, FetchSlide-v4 fp32 on a 2-core Xeon; none of this run's trainings has "
                      "finished); next: .venv/bin/snakemake --cores 1 --configfile mine.yaml")


def test_without_configfile_it_says_whose_study_it_shows_and_which_runs_exist(tmp_path, capsys):
    a_finished_run(tmp_path)
    code, out, err = status(capsys, tmp_path, "--summary")
    assert code == 0
    assert err.splitlines() == [
        "bonus-her status: no --configfile: this is the study of config.yaml alone (run paper, 76 trainings); "
        "results/ also holds mine; for another run pass the --configfile files given to snakemake"]
    assert out[0] == "0 finished, 0 trained, 0 in progress, 76 pending, 0 incomplete of 76 trainings"


def test_a_run_name_that_is_not_the_configs_says_what_to_pass(tmp_path, capsys):
    a_finished_run(tmp_path)
    code, out, err = status(capsys, tmp_path, "--run", "mine")
    assert code == 2 and not out
    assert err.splitlines() == [
        "bonus-her status: error: --run mine: the config files given (config.yaml) are those of run 'paper'; pass "
        "the --configfile files that snakemake was given for run mine (--run only checks them)"]
    code, out, err = status(capsys, tmp_path, "--run", "mine", "--configfile", str(tmp_path / "mine.yaml"))
    assert code == 0 and out[-1].startswith("every training is finished"), err


def test_the_settings_line_counts_only_the_trainings_it_would_retrain(tmp_path, capsys):
    """A cell removed from the config keeps its folder under results/mine: replace_finished
    would not retrain it, so the line does not count it."""
    configfile = a_finished_run(tmp_path, training_change={"polyak": 0.9})
    removed = tmp_path / "results" / "mine" / "cells" / "P10_B-5_NG" / "seed0"
    removed.mkdir(parents=True)
    (removed / "train.json").write_text(json.dumps({"seconds": 8.0, "episodes": 16, "config": {"polyak": 0.9}}))
    code, out, err = status(capsys, tmp_path, "--configfile", str(configfile))
    assert code == 0 and out[4].startswith("snakemake would stop: results/mine holds 3 finished trainings "), out[4]
