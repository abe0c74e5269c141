"""An eval killed with SIGKILL resumes from its journal and ends with the uninterrupted run's outputs.

The three command-line runs share a persistent compilation cache, so only the first one compiles.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from turnpoint_jax.journal import EvalJournal, JournalError, journal_path, output_key, recorded_outputs
from turnpoint_jax.types import Result

from child import HANG_GUARD_S, kill_when_paused

REPO = Path(__file__).resolve().parents[1]
WORLDS = ["utrap:14:seed=4", "gaps:14:seed=4"]
OPTIONS = ["--max-time", "20", "--chunk", "4", "--no-progress"]


def _env(cache: Path) -> dict[str, str]:
    return {
        **os.environ,
        "PYTHONPATH": str(REPO),
        "JAX_PLATFORMS": "cpu",
        # The session's cache where there is one (tests/conftest.py), else this module's own.
        "JAX_COMPILATION_CACHE_DIR": os.environ.get("JAX_COMPILATION_CACHE_DIR") or str(cache),
        "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS": "0",
    }


def _eval(out: Path, cache: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "turnpoint_jax.cli", "eval", *WORLDS, *OPTIONS, "--json", str(out),
            "--csv", str(out.with_suffix(".csv")), *extra]  # fmt: skip


KILL_AT = 6  # results in the journal when the eval is killed (of 28)

# ``turnpoint eval ARGS`` that, once a commit of its journal holds KILL_AT results or more, prints one line
# and waits on its standard input (the test kills it there).
_PAUSED_EVAL = f"""
import sys
from turnpoint_jax import cli, journal

commit = journal.EvalJournal.commit

def commit_then_pause(self):
    commit(self)
    if len(self.results) >= {KILL_AT}:
        print(f"paused: {{len(self.results)}} results", flush=True)
        sys.stdin.readline()

journal.EvalJournal.commit = commit_then_pause
sys.exit(cli.main(sys.argv[1:]))
"""


def _results_in(journal: Path) -> int:
    try:
        return journal.read_text(encoding="utf-8").count('"result"')
    except FileNotFoundError:
        return 0


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("resume")
    cache = tmp / "cache"
    env = _env(cache)
    whole = tmp / "whole.json"
    ref = subprocess.run(
        _eval(whole, cache), cwd=REPO, env=env, capture_output=True, text=True, timeout=HANG_GUARD_S
    )

    killed = tmp / "killed.json"
    journal = journal_path(killed)
    # The child says when its journal holds KILL_AT results and waits there; it is killed while it waits,
    # however fast or slow the machine.
    said, killed_code, child_output = kill_when_paused(
        _PAUSED_EVAL, _eval(killed, cache)[3:], cwd=REPO, env=env
    )
    saved = _results_in(journal)
    before_resume = {p.name for p in tmp.iterdir()}
    if journal.exists():
        shutil.copy(journal, tmp / "partial.journal")  # for the killed-after-writing case below
    resumed = subprocess.run(
        _eval(killed, cache, "--resume"),
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=HANG_GUARD_S,
    )
    return {
        "tmp": tmp,
        "cache": cache,
        "ref": ref,
        "whole": whole,
        "killed": killed,
        "journal": journal,
        "killed_code": killed_code,
        "saved": saved,
        "said": said,
        "child_output": child_output,
        "before_resume": before_resume,
        "resumed": resumed,
    }


def test_the_run_was_killed_part_way_with_its_journal_on_disk(runs):
    assert runs["ref"].returncode == 0, runs["ref"].stderr[-3000:]
    assert runs["said"].startswith("paused:"), runs["child_output"][-3000:]
    assert runs["killed_code"] == -signal.SIGKILL, runs["child_output"][-3000:]
    assert KILL_AT <= runs["saved"] < 28
    assert runs["said"] == f"paused: {runs['saved']} results\n"  # what the child saw is what is on disk
    names = runs["before_resume"]
    assert "killed.json.journal" in names and "killed.json" not in names and "killed.csv" not in names


def test_resume_gives_the_uninterrupted_results_bit_for_bit(runs):
    resumed = runs["resumed"]
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert runs["killed"].read_bytes() == runs["whole"].read_bytes()
    assert runs["killed"].with_suffix(".csv").read_bytes() == runs["whole"].with_suffix(".csv").read_bytes()
    report = json.loads(runs["killed"].read_text())
    assert report["summary"]["n"] == 28 and len(report["worlds"]) == 28


def test_the_journal_is_removed_once_the_outputs_are_written(runs):
    assert not runs["journal"].exists()
    assert not [p for p in runs["tmp"].iterdir() if p.name.endswith(".tmp")]


def _resume(out: Path, runs) -> subprocess.CompletedProcess:
    """``eval --resume`` writing ``out`` (and its CSV), in the module's cache."""
    return subprocess.run(
        _eval(out, runs["cache"], "--resume"),
        cwd=REPO,
        env=_env(runs["cache"]),
        capture_output=True,
        text=True,
        timeout=HANG_GUARD_S,
    )


def test_a_journal_of_another_run_is_refused(runs):
    """Resuming with other inputs (here another horizon) is a one-line error that writes nothing."""
    tmp = runs["tmp"]
    other = tmp / "other.json"
    header = {"journal": "turnpoint-eval", "version": 1, "fingerprint": "0" * 64, "worlds": 28}
    journal_path(other).write_text(json.dumps(header) + "\n")
    proc = _resume(other, runs)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert "other.json.journal: (journal): belongs to a different run" in proc.stderr
    assert not other.exists()


def test_a_run_killed_after_writing_its_outputs_resumes_without_force(runs):
    """Killed between writing the outputs and deleting the journal: --resume rewrites the same bytes."""
    tmp = runs["tmp"]
    late = tmp / "late.json"
    shutil.copy(runs["whole"], late)
    shutil.copy(runs["whole"].with_suffix(".csv"), late.with_suffix(".csv"))
    partial = (tmp / "partial.journal").read_bytes()
    whole_lines = partial[: partial.rfind(b"\n") + 1]  # resuming drops a torn last line before appending
    # What the run records before writing each output:
    records = "".join(json.dumps({"output": output_key(p)}) + "\n" for p in (late, late.with_suffix(".csv")))
    journal_path(late).write_bytes(whole_lines + records.encode())
    proc = _resume(late, runs)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert late.read_bytes() == runs["whole"].read_bytes()
    assert late.with_suffix(".csv").read_bytes() == runs["whole"].with_suffix(".csv").read_bytes()
    assert not journal_path(late).exists()
    # Without a journal, --resume does not license overwriting: the output is kept, one-line error.
    proc = _resume(late, runs)
    assert proc.returncode == 2 and "--force" in proc.stderr and proc.stderr.count("\n") == 1, proc.stderr


def test_resume_keeps_an_existing_file_the_journal_does_not_name(runs):
    """A file at an output path that the interrupted run had not begun to write is not its own: kept."""
    tmp = runs["tmp"]
    mine = tmp / "mine.json"
    precious = mine.with_suffix(".csv")
    precious.write_text("someone else's table\n")
    shutil.copy(tmp / "partial.journal", journal_path(mine))
    proc = _resume(mine, runs)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert "mine.csv: exists, use --force to overwrite" in proc.stderr
    assert precious.read_text() == "someone else's table\n" and not mine.exists()
    assert journal_path(mine).read_bytes() == (tmp / "partial.journal").read_bytes()  # left to resume


# ---------------------------------------------------------------------------------------------
# The journal file itself (no simulation).


def _result(k: float) -> Result:
    f32 = np.float32
    return Result(
        reached=np.bool_(k > 1),
        collided=np.bool_(False),
        timed_out=np.bool_(k <= 1),
        time_to_goal=f32(k * 1.1),
        steps=np.int32(7 * k),
        path_length=f32(k / 3.0),
        mean_speed=f32(np.pi * k),
        min_clearance=f32(np.inf) if k == 0 else f32(1e-7 * k),
        final_pose=np.array([k, -k, 0.1 * k], np.float32) / np.float32(7.0),
        turning_steps=np.int32(k),
        local_minimum_steps=np.int32(0),
        local_minima=np.int32(1),
        escapes=np.int32(0),
        turning_points=np.int32(2),
        angular_accel=f32(0.3 * k),
    )


def test_journal_round_trips_results_exactly_and_ignores_a_torn_last_line(tmp_path):
    path = tmp_path / "r.json.journal"
    j = EvalJournal(path, "f" * 64, 5, resume=False, force=False)
    j.add_results([(0, _result(0)), (3, _result(3))])
    j.add_length(3, 7.25)
    j.add_length(0, float("inf"))
    j.commit()
    j.close()
    with open(path, "a", encoding="utf-8") as f:
        f.write('{"i": 4, "result": {"reach')  # a write cut short by a kill
    again = EvalJournal(path, "f" * 64, 5, resume=True, force=False)
    assert sorted(again.results) == [0, 3] and again.lengths == {3: 7.25, 0: float("inf")}
    for k in (0, 3):
        for name, a, b in zip(Result._fields, again.results[k], _result(k), strict=True):
            assert np.asarray(a).dtype == np.asarray(b).dtype, name
            np.testing.assert_array_equal(a, b, err_msg=name)
    again.add_length(4, 1.5)  # appended after the cut-off torn line, on a line of its own
    again.close()
    lines = path.read_text().splitlines()
    assert len(lines) == 6 and all(json.loads(line) for line in lines)
    assert json.loads(lines[-1]) == {"i": 4, "shortest": 1.5}


def test_journal_refuses_a_different_run_and_an_unresumed_leftover(tmp_path):
    path = tmp_path / "r.json.journal"
    EvalJournal(path, "a" * 64, 3, resume=False, force=False).close()
    with pytest.raises(JournalError, match="belongs to a different run"):
        EvalJournal(path, "b" * 64, 3, resume=True, force=False)
    with pytest.raises(JournalError, match="belongs to a different run"):
        EvalJournal(path, "a" * 64, 4, resume=True, force=False)
    with pytest.raises(JournalError, match="continue it with --resume"):
        EvalJournal(path, "a" * 64, 3, resume=False, force=False)
    fresh = EvalJournal(path, "b" * 64, 3, resume=False, force=True)  # --force starts over
    fresh.finish()
    assert not path.exists()


def test_journal_with_a_corrupt_middle_line_is_an_error(tmp_path):
    path = tmp_path / "r.json.journal"
    j = EvalJournal(path, "a" * 64, 3, resume=False, force=False)
    j.add_length(1, 2.0)
    j.close()
    text = path.read_text().splitlines()
    path.write_text("\n".join([text[0], "garbage", text[1]]) + "\n")
    with pytest.raises(JournalError, match="line 2 is not a JSON object"):
        EvalJournal(path, "a" * 64, 3, resume=True, force=False)


def _journal_with(path: Path, line: dict) -> None:
    """A journal of 3 worlds whose second line is ``line``."""
    EvalJournal(path, "a" * 64, 3, resume=False, force=False).close()
    with open(path, "a", encoding="utf-8") as f:
        f.write(json.dumps(line) + "\n")


def _fields(**changes) -> dict:
    sound = {k: np.asarray(v).tolist() for k, v in zip(Result._fields, _result(1), strict=True)}
    return {**sound, **changes}


@pytest.mark.parametrize(
    ("line", "problem"),
    [
        (
            {"i": 1, "result": _fields(time_to_goal="abc")},
            "line 2: result field 'time_to_goal': expected a number",
        ),
        (
            {"i": 1, "result": _fields(path_length={})},
            "line 2: result field 'path_length': expected a number",
        ),
        ({"i": 1, "result": _fields(reached=0)}, "line 2: result field 'reached': expected true or false"),
        ({"i": 1, "result": _fields(steps=1.5)}, "line 2: result field 'steps': expected a whole number"),
        ({"i": 1, "result": _fields(escapes=-1)}, "line 2: result field 'escapes': expected a whole number"),
        (
            {"i": 1, "result": _fields(final_pose=[1.0, 2.0])},
            "result field 'final_pose': expected a list of 3",
        ),
        ({"i": 1, "shortest": -2.0}, "line 2: bad shortest path -2.0 (expected a length >= 0)"),
        ({"i": 1, "shortest": 10**400}, "line 2: bad shortest path 1000"),
        ({"output": 7}, "line 2: bad output record"),
    ],
    ids=[
        "string",
        "object",
        "int-for-bool",
        "float-for-count",
        "negative-count",
        "short-pose",
        "negative-length",
        "huge-length",
        "output-not-a-path",
    ],  # fmt: skip
)
def test_journal_lines_of_the_wrong_kind_are_an_error_naming_line_and_field(tmp_path, line, problem):
    path = tmp_path / "r.json.journal"
    _journal_with(path, line)
    with pytest.raises(JournalError) as info:
        EvalJournal(path, "a" * 64, 3, resume=True, force=False)
    assert str(info.value).startswith(f"{path}: (journal): ") and problem in str(info.value), info.value


def test_journal_keeps_the_outputs_it_recorded(tmp_path):
    path = tmp_path / "r.json.journal"
    j = EvalJournal(path, "a" * 64, 3, resume=False, force=False)
    j.close()  # as the eval does once the rollouts end
    j.add_output(tmp_path / "r.json")
    j.add_output(tmp_path / "sub" / ".." / "r.csv")
    j.close()
    expected = {str((tmp_path / "r.json").resolve()), str((tmp_path / "r.csv").resolve())}
    assert recorded_outputs(path) == expected
    again = EvalJournal(path, "a" * 64, 3, resume=True, force=False)
    again.close()
    assert again.outputs == expected


def test_a_noise_free_runs_fingerprint_is_the_one_it_had_before_the_noise_fields():
    """Journals written before the robot had noise fields still resume: with the noise off, the fingerprint
    is that of the configuration's fields as they were (the noise fields left out); a noisy run differs."""
    from turnpoint_jax.journal import run_fingerprint
    from turnpoint_jax.types import Gains, SimConfig
    from turnpoint_jax.world import expand_world_args

    entries = [("builtin:paper", s) for s in expand_world_args(["builtin:paper"])]
    cfg = SimConfig()
    noise = ("command_noise_v", "command_noise_w", "pose_noise_xy", "pose_noise_heading")

    class Before:  # the configuration as journals saw it before the noise fields existed
        def flat(self):
            return {k: v for k, v in cfg.flat().items() if k not in noise}

    gains = Gains.paper_dm()
    assert run_fingerprint(entries, gains, cfg, shortest=True) == run_fingerprint(
        entries, gains, Before(), shortest=True
    )
    noisy = cfg.replace(pose_noise_xy=0.02)
    assert run_fingerprint(entries, gains, noisy, shortest=True) != run_fingerprint(
        entries, gains, cfg, shortest=True
    )
