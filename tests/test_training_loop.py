"""The training loop spends exactly the configured budget, one learning-curve point per
epoch (the last one partial), and reports each epoch to the log it is given; a run resumed
after a crash keeps one TensorBoard event per step; the files of a resumed run make a run
record that the results check accepts."""

from __future__ import annotations

import csv
import hashlib
import io
import json
import re

import pytest
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from bonus_her.agent.device import torch_cuda
from bonus_her.analysis.expected import StudyPlan
from bonus_her.analysis.results import check_run_records, read_run_record, run_record, write_run_record
from bonus_her.files.run_files import TrainOutputs
from bonus_her.study.cells import Cell
from bonus_her.study.config import TrainConfig
from bonus_her.training import outputs as outputs_module
from bonus_her.training import progress as progress_module
from bonus_her.training import provenance as provenance_module
from bonus_her.training import train
from bonus_her.training.evaluate import evaluate_to_file
from bonus_her.training.train import Trainer, train_cell

CELL = Cell.parse("50:-1:B")
# 4 episodes per cycle (2 workers x 2 rollouts); 20 episodes are 5 cycles, so the epochs of
# 2 cycles end after cycles 2, 4 and 5: the last epoch is partial.
CONFIG = TrainConfig(env_id="FetchReach-v4", horizon=10, episodes=20, n_workers=2, rollouts_per_worker=2,
                     n_cycles=2, n_batches=3, batch_size=16, n_test_rollouts=1, hidden_units=16, buffer_size=10 * 40)


# Function-scoped although one run would serve every test: mutmut charges the code a fixture
# calls to the first test that sets it up, so a shared run would leave the other tests'
# checks out of every mutant's test selection. A run takes about half a second.
@pytest.fixture
def run(tmp_path):
    out = tmp_path / "loop"
    log = io.StringIO()
    summary = train_cell(CELL, CONFIG, seed=0, outputs=TrainOutputs.in_directory(out), log=log,
                         tensorboard=out / "events")
    return out, summary, log.getvalue()


def test_the_run_spends_the_configured_episodes_and_updates(run):
    _, summary, _ = run
    assert (summary["episodes"], summary["updates"], summary["epochs"]) == (20, 5 * 3, 3)


def test_one_curve_point_per_epoch_the_last_one_partial(run):
    out, summary, _ = run
    with open(out / "curve.csv", newline="") as file:
        rows = list(csv.DictReader(file))
    assert [(int(row["epoch"]), int(row["episodes"]), int(row["updates"])) for row in rows] == [
        (0, 8, 6), (1, 16, 12), (2, 20, 15)]
    # Rates of 8, 8 and 4 episodes: multiples of 1/8 or 1/4 in [0, 1] (never NaN).
    for row, episodes in zip(rows, (8, 8, 4)):
        rate = float(row["train_success_rate"])
        assert 0 <= rate <= 1 and (rate * episodes).is_integer(), row
    timings = (out / "timing.csv").read_text().splitlines()
    assert timings[0] == "epoch,seconds" and [line.split(",")[0] for line in timings[1:]] == ["0", "1", "2"]


def test_each_epoch_is_reported_to_the_given_log(run):
    _, _, log = run
    lines = log.splitlines()
    assert len(lines) == 3, log
    for number, (line, episodes) in enumerate(zip(lines, (8, 16, 20)), start=1):
        assert re.search(rf"\[50:-1:B seed 0\] epoch {number}/3 episodes {episodes} ", line), line


def test_auto_trains_on_the_cpu_where_cuda_is_not_usable_and_says_why_in_the_log_and_train_json(tmp_path):
    cuda = torch_cuda()
    log = io.StringIO()
    summary = train_cell(CELL, CONFIG.with_overrides(device="auto"), seed=0,
                         outputs=TrainOutputs.in_directory(tmp_path / "auto"), log=log)
    notices = [line for line in log.getvalue().splitlines() if line.startswith("device auto:")]
    assert notices == ([] if cuda.usable else [f"device auto: training on the CPU: {cuda.describe()}"])
    assert summary["device"] == summary["provenance"]["device"] == ("cuda" if cuda.usable else "cpu")
    assert summary["config"]["device"] == "auto" and summary["provenance"]["cuda"] == cuda.describe()


def test_the_speed_scalar_is_each_epochs_episodes_over_its_time(run):
    out, _, _ = run
    events = EventAccumulator(str(out / "events"))
    events.Reload()
    speeds = [event.value for event in events.Scalars("speed/episodes_per_second")]
    seconds = [float(line.split(",")[1]) for line in (out / "timing.csv").read_text().splitlines()[1:]]
    assert speeds == pytest.approx([8 / seconds[0], 8 / seconds[1], 4 / seconds[2]], rel=0.02)


def crash_at_the_second_checkpoint(monkeypatch, out, checkpoint, tensorboard=None) -> None:
    """Train until the second epoch's checkpoint is about to be written, then crash (after
    that epoch's events, before its checkpoint), leaving the first epoch's checkpoint."""
    original_save, saves = Trainer.save, []

    def save_then_crash(trainer, path):
        saves.append(path)
        if len(saves) == 2:
            raise KeyboardInterrupt
        original_save(trainer, path)

    monkeypatch.setattr(Trainer, "save", save_then_crash)
    with pytest.raises(KeyboardInterrupt):
        train_cell(CELL, CONFIG, seed=0, outputs=TrainOutputs.in_directory(out), checkpoint=checkpoint,
                   log=io.StringIO(), tensorboard=tensorboard)
    monkeypatch.setattr(Trainer, "save", original_save)


def test_a_run_resumed_after_a_crash_keeps_one_event_per_step(tmp_path, monkeypatch):
    """The crash comes after the second epoch's events were written and before its checkpoint:
    the resumed run redoes that epoch, and its events replace the first try's."""
    checkpoint, events = tmp_path / "run.ckpt", tmp_path / "events"
    crash_at_the_second_checkpoint(monkeypatch, tmp_path / "cell", checkpoint, tensorboard=events)
    log = io.StringIO()
    summary = train_cell(CELL, CONFIG, seed=0, outputs=TrainOutputs.in_directory(tmp_path / "cell"),
                         checkpoint=checkpoint, log=log, tensorboard=events)
    assert "resuming 50:-1:B seed 0" in log.getvalue() and summary["episodes"] == 20
    # It went on from the first epoch's checkpoint: only the second and third epochs ran again.
    assert re.findall(r"\] epoch (\d)/3", log.getvalue()) == ["2", "3"]
    accumulator = EventAccumulator(str(events))
    accumulator.Reload()
    assert [event.step for event in accumulator.Scalars("test/success_rate")] == [8, 16, 20]
    assert not checkpoint.exists()


def fake_code(commit: str, dirty: bool = False):
    return lambda: {"git_commit": commit, "git_dirty": dirty, "package": "0.1.0"}


def test_the_code_version_is_taken_when_the_training_starts(tmp_path, monkeypatch):
    """The checkout moving on while a run trains changes nothing in its record."""
    monkeypatch.setattr(train, "code_version", fake_code("a" * 40))
    original_write = train.write_outputs

    def checkout_moves_then_write(*args):
        monkeypatch.setattr(train, "code_version", fake_code("b" * 40, dirty=True))
        monkeypatch.setattr(provenance_module, "code_version", fake_code("b" * 40, dirty=True))
        return original_write(*args)

    monkeypatch.setattr(train, "write_outputs", checkout_moves_then_write)
    summary = train_cell(CELL, CONFIG, seed=0, outputs=TrainOutputs.in_directory(tmp_path), log=io.StringIO())
    record = summary["provenance"]
    assert (record["git_commit"], record["git_dirty"]) == ("a" * 40, False)
    assert record["code_parts"] == [{"from_episode": 0, "git_commit": "a" * 40, "git_dirty": False, "package": "0.1.0"}]


def test_an_evaluation_records_the_code_version_it_started_with(run, monkeypatch):
    """The checkout moving on while a policy is evaluated changes nothing in its result."""
    out, _, _ = run
    from bonus_her.training import evaluate as evaluate_module

    monkeypatch.setattr(provenance_module, "code_version", fake_code("a" * 40))
    monkeypatch.setattr(evaluate_module, "code_version", fake_code("a" * 40), raising=False)
    original_evaluate = evaluate_module.evaluate_model

    def evaluate_then_checkout_moves(*args, **kwargs):
        result = original_evaluate(*args, **kwargs)
        monkeypatch.setattr(provenance_module, "code_version", fake_code("b" * 40, dirty=True))
        monkeypatch.setattr(evaluate_module, "code_version", fake_code("b" * 40, dirty=True), raising=False)
        return result

    monkeypatch.setattr(evaluate_module, "evaluate_model", evaluate_then_checkout_moves)
    result = evaluate_to_file(out / "model.safetensors", seed=1001, episodes=2, out=out / "eval.json")
    on_disk = json.loads((out / "eval.json").read_text())
    assert (result["provenance"]["git_commit"], result["provenance"]["git_dirty"]) == ("a" * 40, False)
    assert on_disk["provenance"] == result["provenance"]


def test_a_resumed_run_records_the_code_of_each_part(tmp_path, monkeypatch):
    checkpoint = tmp_path / "run.ckpt"
    monkeypatch.setattr(train, "code_version", fake_code("a" * 40))
    crash_at_the_second_checkpoint(monkeypatch, tmp_path / "cell", checkpoint)
    monkeypatch.setattr(train, "code_version", fake_code("c" * 40, dirty=True))
    summary = train_cell(CELL, CONFIG, seed=0, outputs=TrainOutputs.in_directory(tmp_path / "cell"),
                         checkpoint=checkpoint, log=io.StringIO())
    record = summary["provenance"]
    assert record["git_commit"] == "a" * 40
    assert [(part["from_episode"], part["git_commit"], part["git_dirty"]) for part in record["code_parts"]] == [
        (0, "a" * 40, False), (8, "c" * 40, True)]


def test_a_resumed_trainings_files_make_a_run_record_that_passes_every_check(tmp_path, monkeypatch):
    """What training and evaluation write is what the results check accepts: the record of a
    resumed run (two code parts) is written, read back and checked like the pipeline's."""
    checkpoint, out = tmp_path / "run.ckpt", tmp_path / "cell"
    crash_at_the_second_checkpoint(monkeypatch, out, checkpoint)
    train_cell(CELL, CONFIG, seed=0, outputs=TrainOutputs.in_directory(out), checkpoint=checkpoint, log=io.StringIO())
    evaluation = evaluate_to_file(out / "model.safetensors", seed=1001, episodes=2, out=out / "eval.json")
    model_sha256 = hashlib.sha256((out / "model.safetensors").read_bytes()).hexdigest()
    assert evaluation["model_sha256"] == json.loads((out / "train.json").read_text())["model_sha256"] == model_sha256
    assert evaluation["config_sha256"] == CONFIG.sha256()
    plan = StudyPlan(CONFIG, (1001,), 2)
    record = run_record(CELL, 0, out / "train.json", out / "curve.csv", out / "model.safetensors",
                        {1001: out / "eval.json"}, plan)
    assert [part["from_episode"] for part in record["provenance"]["code_parts"]] == [0, 8]
    write_run_record(record, tmp_path / "run.json")
    check_run_records([(tmp_path / "run.json", CELL, 0)], plan, tmp_path / "runs.checked.json")
    assert read_run_record(tmp_path / "run.json") == json.loads(json.dumps(record))


def test_train_json_is_the_returned_summary_with_every_field(run):
    out, summary, _ = run
    on_disk = json.loads((out / "train.json").read_text())
    assert on_disk == json.loads(json.dumps(summary))
    assert set(on_disk) == {"cell", "seed", "env", "train_reward", "train_success_rate", "episodes", "updates",
                            "epochs", "stage_rewards", "replay_rewards", "seconds", "device", "threads", "config",
                            "config_sha256", "model_sha256", "provenance"}
    assert (on_disk["cell"], on_disk["seed"], on_disk["env"], on_disk["threads"]) == ("50:-1:B", 0, "FetchReach-v4", [1])
    assert on_disk["config"] == CONFIG.to_dict() and on_disk["config_sha256"] == CONFIG.sha256()
    assert on_disk["device"] == "cpu" and on_disk["provenance"]["device"] == "cpu"
    # Every training step is in one stage; every replayed transition of 15 updates x 2 workers x 16 in one row.
    assert sum(totals["steps"] for totals in on_disk["stage_rewards"].values()) == 20 * 10
    assert sum(totals["transitions"] for totals in on_disk["replay_rewards"].values()) == 15 * 2 * 16
    # The wall time of the epochs, to the millisecond.
    timings = [float(line.split(",")[1]) for line in (out / "timing.csv").read_text().splitlines()[1:]]
    assert isinstance(on_disk["seconds"], float) and on_disk["seconds"] == round(on_disk["seconds"], 3)
    assert on_disk["seconds"] == pytest.approx(sum(timings), abs=0.01)


def test_curve_csv_has_plain_newlines_and_shortest_float_text(run):
    out, _, _ = run
    raw = (out / "curve.csv").read_bytes()
    assert b"\r" not in raw
    for row in csv.DictReader(io.StringIO(raw.decode())):
        for key in ("train_reward", "test_reward", "test_success_rate"):
            assert row[key] == repr(float(row[key]))


def test_the_thread_count_given_is_used_and_recorded(tmp_path):
    summary = train_cell(CELL, CONFIG.with_overrides(episodes=4), seed=0, outputs=TrainOutputs.in_directory(tmp_path),
                         threads=2, log=io.StringIO())
    assert summary["threads"] == [2] and summary["provenance"]["torch_threads"] == 2


def test_a_damaged_checkpoint_starts_over_as_a_fresh_run_of_the_same_seed_and_threads(tmp_path):
    fresh = tmp_path / "fresh"
    train_cell(CELL, CONFIG, seed=4, outputs=TrainOutputs.in_directory(fresh), threads=2, log=io.StringIO())
    checkpoint, log = tmp_path / "run.ckpt", io.StringIO()
    checkpoint.write_bytes(b"not a checkpoint")
    restarted = tmp_path / "restarted"
    summary = train_cell(CELL, CONFIG, seed=4, outputs=TrainOutputs.in_directory(restarted), checkpoint=checkpoint,
                         threads=2, log=log)
    assert "is unusable" in log.getvalue() and "starting over" in log.getvalue()
    assert (summary["seed"], summary["threads"]) == (4, [2])
    assert (restarted / "curve.csv").read_bytes() == (fresh / "curve.csv").read_bytes()
    assert not checkpoint.exists()


def test_a_checkpoint_from_before_code_parts_resumes_with_the_start_unknown():
    data = progress_module.Progress().to_dict()
    del data["code_parts"]
    progress = progress_module.Progress.from_dict(data)
    assert progress.code_parts == []
    resumed = [{"from_episode": 800, "git_commit": "c" * 40, "git_dirty": False, "package": "0.1.0"}]
    assert outputs_module.first_code_version(resumed) == {"git_commit": None, "git_dirty": None, "package": None}
