"""A committed run restored instead of trained (``restore_from``), by ``python -m dexbev.train`` as by the
``training_run`` asset: the committed files byte for byte, no data and no training; a folder lacking a run's files
or holding another family's policy is refused by name."""

import hashlib
import json

import pytest

from dexbev.paths import project_path
from dexbev.train.cli import main

COMMITTED = project_path("checkpoints/result_lerobot_act")


def _sha256(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_the_training_command_restores_a_committed_run_and_trains_nothing(tmp_path, capsys):
    storage, out = tmp_path / "storage", tmp_path / "out"  # an empty storage: no dataset to train on
    assert main(["screen_lerobot_act_today", "--storage", str(storage), "--out", str(out)]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["reused"] is True and printed["restored_from"] == str(COMMITTED)
    assert printed["sha256"] == _sha256(COMMITTED / "checkpoint.pt") == _sha256(out / "checkpoint.pt")
    assert (out / "losses.json").read_bytes() == (COMMITTED / "losses.json").read_bytes()
    assert not (out / "resume.pt").exists() and not storage.exists()


def test_a_restore_from_a_folder_without_a_run_names_what_it_lacks(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match=r"restore_from .*empty lacks \['checkpoint.pt'"):
        main(["screen_lerobot_act_today", f"restore_from={tmp_path / 'empty'}", "--out", str(tmp_path / "out")])


def test_a_restore_of_another_familys_policy_is_refused(tmp_path):
    with pytest.raises(ValueError, match="is a lerobot policy's, the experiment's model is of the flow family"):
        main(["result_dexbev", f"+restore_from={COMMITTED}", "--out", str(tmp_path / "out")])
