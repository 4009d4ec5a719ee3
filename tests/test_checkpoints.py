"""Crash safety of runs: checkpoints whole or ignored, kills and full disks, the run-folder lock, race-free run
folders, and loading shared runs without unpickling anything."""

import base64
import concurrent.futures
import errno
import json
import os
import pickle
import shutil
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import cloudpickle
import pytest

from magbot_rl import persistence
from magbot_rl.config import TrainConfig, load_config
from magbot_rl.training import checkpoints, main, new_run_dir, run_lock

ROOT = Path(__file__).resolve().parents[1]
# SAC on Reach: a checkpoint every 100 steps, learning from step 50, no evaluations.
SAC = ["configs/reach_sac.yaml", "--set", "eval.every_steps=0", "--set", "algorithm.kwargs.learning_starts=50",
       "--set", "checkpoint_every_steps=100", "--no-progress", "--no-eval"]  # fmt: skip


def transitions_in(buffer: Path) -> int:
    """Transitions in a replay buffer pickle written by this test's own training."""
    with open(buffer, "rb") as file:
        replay = pickle.load(file)
    return int(replay.size() * replay.n_envs)


def only_run(root: Path) -> Path:
    (run_dir,) = [p.parent for p in root.rglob("config.yaml")]
    return run_dir


def checkpoint_folder(root: Path) -> Path | None:
    """`<root>/<config>/<run>/checkpoints` once the training made it (a listing that never enters a folder
    the training may rename or remove meanwhile)."""
    found = [run / "checkpoints" for config in root.iterdir() if config.is_dir() for run in config.iterdir()]
    return found[0] if found and found[0].is_dir() else None


def buffers_being_written(folder: Path) -> list[Path]:
    """Replay buffers inside the temporary folders of saves in progress; a folder sealed or removed between
    the listing and the check is simply not counted."""
    try:
        names = os.listdir(folder)
    except FileNotFoundError:
        return []
    candidates = [folder / name / "replay_buffer.pkl" for name in names if name.startswith(".tmp-")]
    return [path for path in candidates if path.exists()]


def monitor_steps(run_dir: Path) -> int:
    """Env steps of the training episodes logged in the run's monitor files."""
    total = 0
    for path in (run_dir / "monitor").glob("*.monitor.csv"):
        rows = [line.split(",") for line in path.read_text().splitlines()[2:]]
        total += sum(int(row[1]) for row in rows)
    return total


@pytest.mark.parametrize("fault", ["kill", "second ctrl-c"])
def test_a_fault_while_the_replay_buffer_is_written_loses_nothing(tmp_path, fault):
    # A buffer of 300,000 transitions takes a noticeable time to write: the fault lands inside the save.
    command = [sys.executable, str(ROOT / "train.py"), *SAC, "--set", "total_timesteps=100000",
               "--set", "algorithm.kwargs.buffer_size=300000", "--run-dir", str(tmp_path)]  # fmt: skip
    process = subprocess.Popen(
        command, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        # A suite started in the background ignores SIGINT, and a child would inherit that: restore it.
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )  # fmt: skip
    inside, asked_to_stop = False, False
    deadline = time.time() + 400
    try:
        while time.time() < deadline and process.poll() is None:
            folder = checkpoint_folder(tmp_path)
            if folder is not None and (folder / "100_steps/manifest.json").exists():
                if fault == "second ctrl-c" and not asked_to_stop:
                    process.send_signal(signal.SIGINT)  # the first: stop and save
                    asked_to_stop = True
                partial = buffers_being_written(folder)
                if partial:
                    process.send_signal(signal.SIGKILL if fault == "kill" else signal.SIGINT)
                    inside = partial[0].exists()  # the half-written save was still there
                    break
            time.sleep(0.001)
        out, err = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
    assert inside, "the fault did not land inside a checkpoint save"
    if fault == "second ctrl-c":
        assert "stopped at once" in out and "Traceback" not in err, err[-2000:]
    run_dir = only_run(tmp_path)
    done = [s for s, _ in checkpoints(run_dir)]
    assert done[0] == 100 and len(done) == 1  # the interrupted save is not a checkpoint

    assert main(["--resume", str(run_dir), "--set", "total_timesteps=300", "--no-progress", "--no-eval"]) == 0
    assert not list((run_dir / "checkpoints").glob(".tmp-*"))  # a leftover was removed
    assert [s for s, _ in checkpoints(run_dir)] == [100, 200, 300]
    assert transitions_in(run_dir / "checkpoints/300_steps/replay_buffer.pkl") == 300  # none lost, none twice
    assert monitor_steps(run_dir) <= 300  # episodes after the checkpoint were cut from the monitor, not repeated


def test_resume_skips_a_damaged_checkpoint_and_refuses_a_missing_part(tmp_path, capsys):
    assert main([*SAC, "--set", "total_timesteps=200", "--run-dir", str(tmp_path)]) == 0
    run_dir = only_run(tmp_path)
    newest = run_dir / "checkpoints/200_steps/model.zip"
    newest.write_bytes(newest.read_bytes()[:1000])  # truncated after the fact
    capsys.readouterr()
    # The older checkpoint is whole but lost its replay buffer to the newer one: refused, with what to do.
    assert main(["--resume", str(run_dir), "--set", "total_timesteps=300", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "skipping checkpoint" in err and "200_steps/model.zip is" in err
    assert "has no replay_buffer" in err and "--resume-without replay_buffer" in err
    arguments = ["--resume", str(run_dir), "--set", "total_timesteps=300", "--resume-without", "replay_buffer"]
    assert main([*arguments, "--no-progress", "--no-eval"]) == 0
    out = capsys.readouterr()
    assert "resuming from" in out.out and "100_steps (step 100, 0 transitions" in out.out
    assert [s for s, _ in checkpoints(run_dir)] == [100, 200, 300]  # 200 written anew
    assert list((run_dir / "checkpoints/superseded").iterdir())  # the damaged one was set aside, not deleted


def test_a_second_training_of_the_same_run_folder_is_refused(tmp_path, capsys):
    assert main([*SAC, "--set", "total_timesteps=100", "--run-dir", str(tmp_path)]) == 0
    run_dir = only_run(tmp_path)
    capsys.readouterr()
    with run_lock(run_dir):  # as a training in progress holds it
        assert main(["--resume", str(run_dir), "--set", "total_timesteps=200", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert f"being trained by another process (pid {os.getpid()})" in err and "Traceback" not in err
    assert [s for s, _ in checkpoints(run_dir)] == [100]  # nothing was written by the refused one


def test_a_truncated_evaluation_history_does_not_stop_a_resume(tmp_path, capsys):
    arguments = [*SAC, "--set", "eval.every_steps=100", "--set", "eval.episodes=1"]
    assert main([*arguments, "--set", "total_timesteps=200", "--run-dir", str(tmp_path)]) == 0
    run_dir = only_run(tmp_path)
    history = run_dir / "eval/evaluations.npz"
    history.write_bytes(history.read_bytes()[:100])  # as a kill inside SB3's own np.savez left it
    capsys.readouterr()
    assert main(["--resume", str(run_dir), "--set", "total_timesteps=300", "--no-progress", "--no-eval"]) == 0
    assert "evaluation history starts again" in capsys.readouterr().err
    import numpy as np

    with np.load(history) as evaluations:
        assert list(evaluations["timesteps"]) == [300]  # on the uninterrupted schedule, every 100 steps


def test_a_kill_between_the_renames_of_a_replaced_unit_loses_neither(tmp_path):
    # best/ is replaced by two renames: old -> .tmp-best-retired-<pid>, new -> best. Killed between them, the next
    # start gives the retired one its name back and removes only the unsealed leftovers.
    temporary = persistence.begin_unit(tmp_path, "best")
    (temporary / "model.zip").write_bytes(b"old")
    persistence.commit_unit(temporary, "best", {"steps": 100})
    os.replace(tmp_path / "best", tmp_path / ".tmp-best-retired-123")
    (tmp_path / ".tmp-best-456").mkdir()  # the new one, never sealed
    removed = persistence.remove_temporaries(tmp_path)
    assert removed == [tmp_path / ".tmp-best-456"]
    assert persistence.read_manifest(tmp_path / "best")["steps"] == 100


def test_simultaneous_runs_get_their_own_folders(tmp_path):
    config = TrainConfig(name="race")
    with concurrent.futures.ThreadPoolExecutor(32) as pool:
        folders = list(pool.map(lambda _: new_run_dir(tmp_path, config), range(320)))
    assert len(set(folders)) == 320 and all(f.is_dir() and not any(f.iterdir()) for f in folders)


def test_a_full_disk_keeps_the_last_complete_checkpoint(tmp_path, monkeypatch, capsys):
    from stable_baselines3.common.base_class import BaseAlgorithm

    original, calls = BaseAlgorithm.save, []

    def save_until_the_disk_is_full(self, path, *args, **kwargs):
        calls.append(path)
        if len(calls) == 2:  # the second checkpoint: half a file, then ENOSPC
            Path(path).write_bytes(b"PK\x03\x04 half a zip")
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return original(self, path, *args, **kwargs)

    monkeypatch.setattr(BaseAlgorithm, "save", save_until_the_disk_is_full)
    assert main([*SAC, "--set", "total_timesteps=300", "--run-dir", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "No space left on device" in err and "last complete checkpoint" in err and "Traceback" not in err
    run_dir = only_run(tmp_path)
    assert [s for s, _ in checkpoints(run_dir)] == [100]
    assert not list((run_dir / "checkpoints").glob(".tmp-*"))
    persistence.read_manifest(run_dir / "checkpoints/100_steps")  # whole, buffer included
    assert transitions_in(run_dir / "checkpoints/100_steps/replay_buffer.pkl") == 100


def test_unusable_run_folders_give_one_line(tmp_path, capsys):
    a_file = tmp_path / "runs.txt"
    a_file.write_text("")
    assert main([*SAC, "--set", "total_timesteps=10", "--run-dir", str(a_file)]) == 2
    assert "is a file, not a folder" in capsys.readouterr().err
    locked = tmp_path / "read-only"
    locked.mkdir()
    # chattr +i stops even root from writing (chmod does not); without root, chmod does.
    protect = ["chattr", "+i", str(locked)] if os.geteuid() == 0 else ["chmod", "555", str(locked)]
    subprocess.run(protect, check=True)
    try:
        assert main([*SAC, "--set", "total_timesteps=10", "--run-dir", str(locked)]) == 2
    finally:
        subprocess.run(["chattr", "-i", str(locked)] if os.geteuid() == 0 else ["chmod", "755", str(locked)])
    err = capsys.readouterr().err
    assert "cannot create a run folder" in err and "Traceback" not in err


# ---------------------------------------------------------------------- loading without unpickling
class WritesAFile:
    """Unpickling this runs ``touch`` on a marker file: what a hostile checkpoint would do."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return os.system, (f"touch {self.marker}",)


def serialized(marker: Path) -> dict:
    return {
        ":type:": "<class 'object'>",
        ":serialized:": base64.b64encode(cloudpickle.dumps(WritesAFile(marker))).decode(),
    }


@pytest.fixture(scope="module")
def shared_run(tmp_path_factory) -> Path:
    """A finished PPO run with normalised observations (as someone would share it)."""
    root = tmp_path_factory.mktemp("shared")
    arguments = ["configs/reach_ppo.yaml", "--set", "total_timesteps=64", "--set", "algorithm.kwargs.n_steps=64",
                 "--set", "algorithm.kwargs.batch_size=64", "--set", "eval.every_steps=0", "--run-dir", str(root),
                 "--no-progress", "--no-eval"]  # fmt: skip
    assert main(arguments) == 0
    return only_run(root)


def rewrite_data(model_file: Path, change) -> None:
    """Rewrite the JSON ``data`` entry of an SB3 zip (and re-seal the unit's manifest, as an attacker would)."""
    with zipfile.ZipFile(model_file) as archive:
        entries = {name: archive.read(name) for name in archive.namelist()}
    data = json.loads(entries["data"])
    change(data)
    entries["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(model_file, "w") as archive:
        for name, content in entries.items():
            archive.writestr(name, content)
    unit = model_file.parent
    files = {p.name: {"bytes": p.stat().st_size, "sha256": persistence._sha256(p)}
             for p in unit.iterdir() if p.name != persistence.MANIFEST}  # fmt: skip
    (unit / persistence.MANIFEST).write_text(json.dumps({"files": files}))


def evaluate(run_dir: Path, tmp_path: Path, *extra) -> subprocess.CompletedProcess:
    report = tmp_path / "report.json"
    command = [sys.executable, str(ROOT / "eval.py"), str(run_dir), "--episodes", "1", "--json", str(report), *extra]
    return subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=300)


def test_the_payload_is_live(tmp_path):
    marker = tmp_path / "ran"
    cloudpickle.loads(base64.b64decode(serialized(marker)[":serialized:"]))
    assert marker.exists()  # what the tests below keep from happening


def test_eval_never_unpickles_a_shared_run(shared_run, tmp_path):
    run_dir = shutil.copytree(shared_run, tmp_path / "run")
    marker = tmp_path / "ran"

    # Every pickled entry SB3 knows is replaced by a payload: each is rebuilt from the config instead, so the run
    # evaluates and the payload never runs.
    def poison(data: dict) -> None:
        pickled = [k for k, v in data.items() if isinstance(v, dict) and ":serialized:" in v]
        data.update({k: {**data[k], **serialized(marker)} for k in pickled})

    rewrite_data(run_dir / "final/model.zip", poison)
    shutil.rmtree(run_dir / "best", ignore_errors=True)
    result = evaluate(run_dir, tmp_path)
    assert result.returncode == 0, result.stderr[-2000:]
    assert not marker.exists() and json.loads((tmp_path / "report.json").read_text())["episodes"] == 1
    # An entry the loader does not know is refused rather than unpickled.
    rewrite_data(run_dir / "final/model.zip", lambda data: data.update({"surprise": serialized(marker)}))
    result = evaluate(run_dir, tmp_path)
    assert result.returncode == 2 and "'surprise'" in result.stderr and "--trust-pickle" in result.stderr
    assert not marker.exists() and "Traceback" not in result.stderr


def test_eval_refuses_plain_entries_that_sb3_never_writes(shared_run, tmp_path):
    # SB3's load copies every entry onto the model, and gives a string "env" to gym.make, which imports the module
    # named before the colon: here the standard library's "this", which prints the Zen of Python when imported.
    run_dir = shutil.copytree(shared_run, tmp_path / "run")
    shutil.rmtree(run_dir / "best", ignore_errors=True)
    rewrite_data(run_dir / "final/model.zip", lambda data: data.update({"env": "this:Nope-v0"}))
    result = evaluate(run_dir, tmp_path)
    assert result.returncode == 2 and "'env'" in result.stderr and "The Zen of Python" not in result.stdout


def test_eval_refuses_an_old_style_normalisation_pickle(shared_run, tmp_path):
    run_dir = shutil.copytree(shared_run, tmp_path / "run")
    marker = tmp_path / "ran"
    shutil.rmtree(run_dir / "best", ignore_errors=True)
    unit = run_dir / "final"
    (unit / "vecnormalize.npz").unlink()
    (unit / "vecnormalize.pkl").write_bytes(pickle.dumps(WritesAFile(marker)))
    rewrite_data(unit / "model.zip", lambda data: None)  # re-seal the manifest without the npz
    result = evaluate(run_dir, tmp_path)
    assert result.returncode == 2 and "are a pickle" in result.stderr and "--trust-pickle" in result.stderr
    assert not marker.exists()


def test_config_of_a_shared_run_is_read_as_data(shared_run, tmp_path):
    run_dir = shutil.copytree(shared_run, tmp_path / "run")
    marker = tmp_path / "ran"
    (run_dir / "config.yaml").write_text(f"!!python/object/apply:os.system ['touch {marker}']\n")
    result = evaluate(run_dir, tmp_path)
    assert result.returncode == 2 and not marker.exists() and "Traceback" not in result.stderr
    assert load_config(ROOT / "configs/reach_ppo.yaml").env.id == "MagBot/Reach-v0"


def test_eval_checks_its_output_paths_before_any_episode(tmp_path):
    a_file = tmp_path / "taken"
    a_file.write_text("")
    # 100,000 episodes would take hours: the refusal has to come first.
    command = [sys.executable, str(ROOT / "eval.py"), "--policy", "scripted", "--env", "MagBot/Reach-v0",
               "--episodes", "100000", "--json", str(a_file / "metrics.json")]  # fmt: skip
    result = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert result.returncode == 2 and "--json" in result.stderr and "cannot create its folder" in result.stderr
    nested = tmp_path / "new" / "folder" / "metrics.json"  # a folder that does not exist yet is made
    command[-3:] = ["1", "--json", str(nested)]
    assert subprocess.run(command, cwd=ROOT, capture_output=True, timeout=120).returncode == 0
    assert json.loads(nested.read_text())["episodes"] == 1


def test_the_committed_reach_policy_evaluates_from_a_clone_without_pickles(tmp_path):
    committed = ROOT / "docs/results/reach_ppo"
    assert not list(committed.rglob("*.pkl"))
    report = tmp_path / "reach.json"
    command = [sys.executable, str(ROOT / "eval.py"), str(committed), "--episodes", "5", "--json", str(report)]
    result = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    metrics = json.loads(report.read_text())
    recorded = json.loads((ROOT / "docs/results/reach_ppo.json").read_text())  # the README's row, 100 episodes
    assert metrics["success_rate"] == 1.0 == recorded["success_rate"]
