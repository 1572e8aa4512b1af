"""A stage's progress: one line per stage when stderr is not a terminal (a log file, a pipe), a bar when it is."""

import subprocess
import sys

from dexbev.progress import StageLine, progress_bar


def test_a_stage_writes_one_line_when_stderr_is_not_a_terminal(capsys, monkeypatch):
    monkeypatch.delenv("DEXBEV_PROGRESS", raising=False)
    bar = progress_bar(total=5, desc="train demo", unit="step", initial=2)
    assert isinstance(bar, StageLine)  # pytest's captured stderr is no terminal
    for _ in range(3):
        bar.update(1)
        bar.set_postfix(loss="0.123")
    bar.close()
    assert sum(1 for _ in progress_bar(range(4), desc="ingest d", unit="episode")) == 4
    assert list(progress_bar(range(2), desc="quiet", disable=True)) == [0, 1]
    lines = capsys.readouterr().err.splitlines()
    assert lines == ["train demo: 5/5 steps in 0 s, 2 done before (loss=0.123)", "ingest d: 4/4 episodes in 0 s"]


def test_a_real_ingest_into_a_log_file_is_one_line(sim_storage, sim_cfg, tmp_path):
    """The raw stage of a LeRobot dataset, run the way `make demo > log` runs it: its stderr a file."""
    import json

    from omegaconf import OmegaConf

    from dexbev.config import replace_sections
    from tests.data.test_bad_input import _copy_source, _lerobot_mapping
    from tests.data.test_crashes import INGEST_SCRIPT

    cfg = replace_sections(sim_cfg, source=dict(_lerobot_mapping(_copy_source(sim_storage, tmp_path))))
    config = json.dumps(OmegaConf.to_container(cfg, resolve=True))
    script = INGEST_SCRIPT.replace("progress=False", "progress=True")
    log = tmp_path / "log"
    with open(log, "w") as out:
        subprocess.run(
            [sys.executable, "-c", script, config, str(tmp_path / "raw"), str(tmp_path / "work")],
            stderr=out,
            stdout=out,
            check=True,
        )
    lines = [line for line in log.read_text().splitlines() if "ingest" in line]
    assert len(lines) == 1 and lines[0].startswith("ingest sim_lift_panda: 2/2 episodes in "), log.read_text()
    assert "\r" not in log.read_text()
