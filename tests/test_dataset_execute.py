"""Execution: byte identity across worker counts and Dask, kill-and-resume, refusals, CLI."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import test_dataset_doubles as doubles

from synth.app.cli import main
from synth.dataset import generate, loads_spec, read_dataset
from synth.dataset.execute import OutputExistsError, write_shard_pair
from synth.dataset.journal import read_journal
from synth.dataset.simulate import simulate_scenario

TESTS = Path(__file__).resolve().parent

SPEC = """
[dataset]
seed = 11
records_per_shard = 2
[parameters]
crack_level_pct = [0, 20, 50]
rpm = [1000, 1500]
snr_db = [20]
duration_s = [0.2]
fs_hz = [5000]
[output]
mcap_block = 250
"""


def tree_bytes(out: Path) -> dict[str, bytes]:
    return {str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("*"))
            if p.is_file()}


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "ds"
    generate(loads_spec(SPEC), out, simulate=doubles.fake_simulate, workers=1)
    return out


def test_one_and_two_workers_give_identical_bytes(reference, tmp_path):
    summary = generate(loads_spec(SPEC), tmp_path / "two", simulate=doubles.fake_simulate,
                       workers=2)
    assert summary["workers"] == 2 and summary["shards_written"] == 3
    ref, two = tree_bytes(reference), tree_bytes(tmp_path / "two")
    assert sorted(ref) == ["gearcm-folder.json", "manifest.json", "mcap/part-00000.mcap",
                           "mcap/part-00001.mcap", "mcap/part-00002.mcap",
                           "parquet/part-00000.parquet",
                           "parquet/part-00001.parquet", "parquet/part-00002.parquet"]
    assert ref == two


def test_dask_local_cluster_gives_identical_bytes(reference, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                                  dashboard_address=None) as cluster:
        summary = generate(loads_spec(SPEC), tmp_path / "dask",
                           simulate=doubles.fake_simulate, scheduler=cluster.scheduler_address)
    assert summary["scheduler"].startswith("tcp://") and summary["shards_written"] == 3
    assert tree_bytes(tmp_path / "dask") == tree_bytes(reference)


def test_sigkill_mid_run_then_rerun_completes_exactly(tmp_path, monkeypatch):
    spec_path = tmp_path / "spec.toml"
    spec_path.write_text(SPEC)
    out = tmp_path / "killed"
    env = dict(os.environ, PYTHONPATH=f"{TESTS}{os.pathsep}{os.environ.get('PYTHONPATH', '')}",
               GEARCM_TEST_DELAY="0.25")
    proc = subprocess.Popen(
        [sys.executable, "-m", "synth.app.cli", "generate", str(spec_path), str(out),
         "--simulator", "test_dataset_doubles:slow_simulate", "--workers", "2",
         "--no-progress"], env=env, start_new_session=True,
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 60
    try:
        # Kill once a shard is journalled: a shard whose files exist but whose journal
        # line was not yet written is (rightly) written again, which would not test resume.
        while not read_journal(out):
            assert proc.poll() is None, proc.stderr.read().decode()
            assert time.monotonic() < deadline, "no shard journalled in 60 s"
            time.sleep(0.02)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the run and its worker processes
        proc.wait()
    assert proc.returncode == -signal.SIGKILL
    before = json.loads((out / "manifest.json").read_text())
    assert before["complete"] is False
    assert len(list((out / "mcap").glob("part-*.mcap"))) < 3, "killed too late to test resume"

    monkeypatch.setenv("GEARCM_TEST_DELAY", "0")
    summary = generate(loads_spec(SPEC), out, simulate=doubles.slow_simulate, workers=1)
    assert summary["shards_resumed"] >= 1 and summary["shards_written"] >= 1
    assert summary["shards_resumed"] + summary["shards_written"] == 3
    # The same bytes as an uninterrupted run with the same simulator.
    clean = tmp_path / "clean"
    generate(loads_spec(SPEC), clean, simulate=doubles.slow_simulate, workers=1)
    assert tree_bytes(out) == tree_bytes(clean)
    assert not list(out.rglob("*.tmp"))
    # No record missing, duplicated or corrupt (readers recheck contents and CRCs).
    ids = [s.scenario_id for s in loads_spec(SPEC).scenarios()]
    for fmt in ("parquet", "mcap"):
        assert list(read_dataset(out, fmt)["scenario_id"]) == ids


def _alive(pid: int) -> bool:
    """A process that exists and is not a zombie (an orphan's zombie may wait for a reaper)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError, IndexError):
        return False
    return state not in ("Z", "X")


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc (Linux)")
def test_workers_die_with_their_parent(tmp_path):
    """SIGKILL of the parent only: its spawned workers notice and end (no orphan writes on)."""
    spec_path = tmp_path / "spec.toml"
    spec_path.write_text(SPEC)
    pids = tmp_path / "pids"
    pids.mkdir()
    env = dict(os.environ, PYTHONPATH=f"{TESTS}{os.pathsep}{os.environ.get('PYTHONPATH', '')}",
               GEARCM_TEST_DELAY="120", GEARCM_TEST_PID_DIR=str(pids))
    proc = subprocess.Popen(
        [sys.executable, "-m", "synth.app.cli", "generate", str(spec_path),
         str(tmp_path / "out"), "--simulator", "test_dataset_doubles:pid_slow_simulate",
         "--workers", "2", "--no-progress"], env=env, start_new_session=True,
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while len(list(pids.iterdir())) < 2:  # both workers are inside a 120 s scenario
            assert proc.poll() is None and time.monotonic() < deadline
            time.sleep(0.05)
        workers = [int(p.name) for p in pids.iterdir()]
        os.kill(proc.pid, signal.SIGKILL)  # the parent alone, not its process group
        proc.wait()
        deadline = time.monotonic() + 30  # the watchdog polls every 0.2 s
        while any(_alive(w) for w in workers) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not any(_alive(w) for w in workers), "workers outlived their parent"
        assert not list((tmp_path / "out" / "mcap").glob("part-*.mcap"))
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


def test_batch_simulator_gives_the_same_records(reference, tmp_path, monkeypatch):
    log = tmp_path / "batches.txt"
    monkeypatch.setenv("GEARCM_TEST_BATCH_LOG", str(log))
    out = tmp_path / "batch"
    generate(loads_spec(SPEC), out, simulate=doubles.BatchSimulator(), workers=1)
    assert log.read_text().split() == ["2", "2", "2"]  # one call per shard
    ref, got = tree_bytes(reference), tree_bytes(out)
    # Same samples; only the simulator's name in the metadata differs.
    for fmt in ("parquet", "mcap"):
        a, b = read_dataset(reference, fmt), read_dataset(out, fmt)
        for ch in ("accel_y", "tach"):
            assert all(x.tobytes() == y.tobytes() for x, y in zip(a[ch], b[ch], strict=True))
    assert json.loads(got["manifest.json"])["identity"]["simulator"] == \
        "test_dataset_doubles:BatchSimulator"
    assert ref.keys() == got.keys()


def _interrupted_copy(reference, out, journal_shards):
    """A copy of the reference as an interrupted run leaves it: complete false, a journal."""
    import shutil
    shutil.copytree(reference, out)
    manifest = json.loads((out / "manifest.json").read_text())
    shards = manifest.pop("shards")
    (out / "manifest.json").write_text(json.dumps(dict(manifest, complete=False)))
    (out / "shards.jsonl").write_text("".join(json.dumps(s) + "\n" for s in shards
                                              if s["name"] in journal_shards))


def test_interrupted_shard_files_are_redone(reference, tmp_path):
    out = tmp_path / "partial"
    _interrupted_copy(reference, out, {"part-00000", "part-00001", "part-00002"})
    (out / "mcap" / "part-00001.mcap").unlink()                    # killed between renames
    (out / "parquet" / "part-00002.parquet").write_bytes(b"PAR1")  # not a whole shard
    (out / "mcap" / ".part-00002.mcap.123.tmp").write_bytes(b"half")
    summary = generate(loads_spec(SPEC), out, simulate=doubles.fake_simulate, workers=1)
    assert (summary["shards_resumed"], summary["shards_written"]) == (1, 2)
    assert summary["temporaries_removed"] == 1
    assert [d.split(":")[0] for d in summary["shards_damaged"]] == ["part-00002"]
    assert tree_bytes(out) == tree_bytes(reference)


def test_a_shard_without_a_recorded_digest_is_redone(reference, tmp_path):
    """Written, but the run died before its journal line: it cannot be verified, so redo it."""
    out = tmp_path / "unrecorded"
    _interrupted_copy(reference, out, {"part-00000"})
    summary = generate(loads_spec(SPEC), out, simulate=doubles.fake_simulate, workers=1)
    assert (summary["shards_resumed"], summary["shards_written"]) == (1, 2)
    assert summary["shards_damaged"] == []
    assert tree_bytes(out) == tree_bytes(reference)


@pytest.mark.parametrize("kind", ["parquet", "mcap"])
def test_a_flipped_byte_in_a_complete_shard_is_named_and_not_blessed(reference, tmp_path, kind):
    """Acceptance: the rerun names the shard, rewrites it, and the manifest keeps the digest
    of the good bytes (not of the corrupt file)."""
    import shutil
    out = tmp_path / "flipped"
    shutil.copytree(reference, out)
    path = out / kind / f"part-00001.{kind}"
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0x01
    path.write_bytes(bytes(data))
    summary = generate(loads_spec(SPEC), out, simulate=doubles.fake_simulate, workers=1)
    assert len(summary["shards_damaged"]) == 1
    assert summary["shards_damaged"][0].startswith(f"part-00001: part-00001.{kind}")
    assert (summary["shards_resumed"], summary["shards_written"]) == (2, 1)
    assert tree_bytes(out) == tree_bytes(reference)  # rewritten, manifest digests unchanged


def test_complete_dataset_rerun_is_a_no_op(reference, tmp_path):
    import shutil
    out = tmp_path / "again"
    shutil.copytree(reference, out)
    summary = generate(loads_spec(SPEC), out, simulate=doubles.fake_simulate, workers=2)
    assert (summary["shards_resumed"], summary["shards_written"]) == (3, 0)
    assert tree_bytes(out) == tree_bytes(reference)


def test_an_interrupted_rerun_of_a_complete_dataset_keeps_its_digests(reference, tmp_path,
                                                                       monkeypatch):
    """A rerun rewrites the manifest as incomplete before its work: the complete manifest's
    digests go to the journal first, so that a rerun interrupted then still resumes every
    good shard instead of simulating the whole dataset again."""
    import shutil

    import synth.dataset.execute as ex

    out = tmp_path / "again"
    shutil.copytree(reference, out)
    (out / "mcap" / "part-00001.mcap").unlink()   # one shard to redo, so the rerun has work

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    with monkeypatch.context() as m:
        m.setattr(ex, "_run_shards", interrupted)
        with pytest.raises(KeyboardInterrupt):
            generate(loads_spec(SPEC), out, simulate=doubles.fake_simulate, workers=1)
    assert json.loads((out / "manifest.json").read_text())["complete"] is False
    summary = generate(loads_spec(SPEC), out, simulate=doubles.fake_simulate, workers=1)
    assert (summary["shards_resumed"], summary["shards_written"]) == (2, 1)
    assert tree_bytes(out) == tree_bytes(reference)


def test_another_specs_folder_is_refused_unless_overwrite(reference, tmp_path):
    import shutil
    out = tmp_path / "other"
    shutil.copytree(reference, out)
    other = loads_spec(SPEC.replace("seed = 11", "seed = 12"))
    with pytest.raises(OutputExistsError, match="holds another dataset: spec_hash"):
        generate(other, out, simulate=doubles.fake_simulate, workers=1)
    with pytest.raises(OutputExistsError, match="simulator"):
        generate(loads_spec(SPEC), out, simulate=doubles.slow_simulate, workers=1)
    assert tree_bytes(out) == tree_bytes(reference)  # untouched by the refusals
    (out / "parquet" / "part-00099.parquet").write_bytes(b"stale")
    summary = generate(other, out, simulate=doubles.fake_simulate, workers=1, overwrite=True)
    assert summary["shards_written"] == 3
    assert json.loads((out / "manifest.json").read_text())["identity"]["spec_hash"] == \
        other.spec_hash
    # --overwrite replaces the folder whole: nothing of the old dataset is left behind.
    assert not (out / "parquet" / "part-00099.parquet").exists()
    assert not list(tmp_path.glob(".other.*"))  # and the renamed-aside old folder is gone
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "data.csv").write_text("1,2")
    for overwrite in (False, True):  # a folder gearcm did not write is never replaced
        with pytest.raises(ValueError, match="is not empty and is not a gearcm dataset"):
            generate(other, foreign, simulate=doubles.fake_simulate, workers=1,
                     overwrite=overwrite)
    assert [p.name for p in foreign.iterdir()] == ["data.csv"]


def test_a_failed_runs_leftovers_do_not_block_the_corrected_rerun(reference, tmp_path):
    out = tmp_path / "failed"
    with pytest.raises(ValueError, match="record has 999 samples"):
        generate(loads_spec(SPEC), out, simulate=doubles.wrong_length_simulate, workers=1)
    assert not out.exists()  # nothing of value was written: no folder is left
    spec = loads_spec(SPEC.replace("records_per_shard = 2", "records_per_shard = 1"))
    with pytest.raises(ValueError, match="record has 999 samples"):
        generate(spec, out, simulate=doubles.fail_after_first_simulate, workers=1)
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["complete"] is False and "999 samples" in manifest["failed"]
    summary = generate(loads_spec(SPEC), out, simulate=doubles.fake_simulate, workers=1)
    assert summary["shards_written"] == 3
    assert tree_bytes(out) == tree_bytes(reference)


def test_a_bad_record_is_a_clear_error(tmp_path):
    with pytest.raises(ValueError, match="record has 999 samples, duration_s \\* fs_hz asks "
                                         "for 1000"):
        generate(loads_spec(SPEC), tmp_path / "bad", simulate=doubles.wrong_length_simulate,
                 workers=1)
    spec = loads_spec(SPEC + "channels = ['accel_y']\n")
    with pytest.raises(ValueError, match=r"channels \['accel_y', 'tach'\], the spec asks for "
                                         r"\['accel_y'\]"):
        generate(spec, tmp_path / "bad2", simulate=doubles.fake_simulate, workers=1)


def test_default_simulator_record_fits_and_cli_reports_physics_errors(tmp_path, capsys):
    scenario = loads_spec(SPEC).scenarios()[0]   # healthy: needs no calibration table
    record = simulate_scenario(scenario)
    assert record.n_samples == scenario.n_samples and record.fs_hz == scenario.fs_hz
    assert list(record.waveforms) == ["accel_y", "tach"]
    # A cracked MLL scenario needs θ from the calibration table (10-40°): a one-line error.
    spec_path = tmp_path / "spec.toml"
    spec_path.write_text(SPEC.replace("[0, 20, 50]", "[50]\ncrack_angle_deg = [60]")
                         .replace("fs_hz = [5000]", "fs_hz = [25600]"))
    assert main(["generate", str(spec_path), str(tmp_path / "o"), "--workers", "1",
                 "--no-progress"]) == 2
    assert "calibration" in capsys.readouterr().err


def test_cli_generate_json_summary(tmp_path, capsys, reference):
    spec_path = tmp_path / "spec.toml"
    spec_path.write_text(SPEC)
    out = tmp_path / "cli"
    rc = main(["generate", str(spec_path), str(out), "--json", "--workers", "1",
               "--simulator", "test_dataset_doubles:fake_simulate"])
    captured = capsys.readouterr()
    assert rc == 0
    summary = json.loads(captured.out)
    assert summary["scenarios"] == 6 and summary["shards"] == 3
    assert "6/6" not in captured.err  # --json: no progress bar
    assert tree_bytes(out) == tree_bytes(reference)
    # Without --json the bar goes to stderr.
    assert main(["generate", str(spec_path), str(out), "--workers", "1", "--overwrite",
                 "--simulator", "test_dataset_doubles:fake_simulate"]) == 0
    assert "6/6" in capsys.readouterr().err
    assert tree_bytes(out) == tree_bytes(reference)
    # Refusal and bad input are one-line errors with exit code 2.
    spec_path.write_text(SPEC.replace("seed = 11", "seed = 13"))
    assert main(["generate", str(spec_path), str(out), "--no-progress",
                 "--simulator", "test_dataset_doubles:fake_simulate"]) == 2
    assert "--overwrite" in capsys.readouterr().err
    spec_path.write_text("[parameters]\nrpm = []\n")
    assert main(["generate", str(spec_path), str(out)]) == 2
    assert "parameters.rpm is empty" in capsys.readouterr().err
    assert main(["generate", "default", str(out), "--simulator", "nosuchmodule:f"]) == 2
    assert "--simulator" in capsys.readouterr().err


@pytest.mark.slow
def test_full_size_records_identical_across_executors(tmp_path):
    """The default-suite identity tests at the benchmark's record size (1 s at 25.6 kHz)."""
    distributed = pytest.importorskip("distributed")
    spec = loads_spec(SPEC.replace("duration_s = [0.2]", "duration_s = [1.0]")
                      .replace("fs_hz = [5000]", "fs_hz = [25600]")
                      .replace("records_per_shard = 2", "records_per_shard = 5")
                      .replace("mcap_block = 250", "mcap_block = 1024")
                      .replace("snr_db = [20]", "snr_db = [10, 20, 30, 40, 50, 60, 70]"))
    assert spec.n_scenarios == 42
    generate(spec, tmp_path / "one", simulate=doubles.fake_simulate, workers=1)
    generate(spec, tmp_path / "two", simulate=doubles.fake_simulate, workers=2)
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                                  dashboard_address=None) as cluster:
        generate(spec, tmp_path / "dask", simulate=doubles.fake_simulate,
                 scheduler=cluster.scheduler_address)
    one = tree_bytes(tmp_path / "one")
    assert len(one) == 1 + 2 * 9
    assert one == tree_bytes(tmp_path / "two") == tree_bytes(tmp_path / "dask")
    df = read_dataset(tmp_path / "two", "mcap")
    assert len(df) == 42 and {len(w) for w in df["accel_y"]} == {25600}


def test_shard_pair_writer_leaves_nothing_behind_on_error(tmp_path):
    """Both stages write shards with it: a failing writer leaves no temporary and no target."""
    from synth.dataset.execute import write_shard_pair

    pq_path, mc_path = tmp_path / "a.parquet", tmp_path / "a.mcap"

    def boom(tmp):
        tmp.write_bytes(b"half")
        raise OSError("disk full (simulated)")

    with pytest.raises(OSError, match="disk full"):
        write_shard_pair(pq_path, mc_path, lambda tmp: tmp.write_bytes(b"pq"), boom)
    assert list(tmp_path.iterdir()) == []
    digests = write_shard_pair(pq_path, mc_path, lambda tmp: tmp.write_bytes(b"pq"),
                               lambda tmp: tmp.write_bytes(b"mcap"))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.mcap", "a.parquet"]
    assert digests["parquet_bytes"] == 2 and digests["mcap_bytes"] == 4


def test_shard_pair_halves_write_what_the_whole_writes(tmp_path):
    """A local run's workers write and hash the temporaries and the command commits them
    (journal.write_shard_temporaries, commit_shard_pair): the same files and digests as
    write_shard_pair; nothing is at the targets before the commit, and a commit that fails
    leaves no temporary."""
    from synth.dataset.journal import commit_shard_pair, write_shard_temporaries

    def pq(tmp):
        tmp.write_bytes(b"parquet bytes")

    def mc(tmp):
        tmp.write_bytes(b"mcap")

    whole = write_shard_pair(tmp_path / "w.parquet", tmp_path / "w.mcap", pq, mc)
    written = write_shard_temporaries(tmp_path / "h.parquet", tmp_path / "h.mcap", pq, mc)
    assert not (tmp_path / "h.parquet").exists() and not (tmp_path / "h.mcap").exists()
    assert all(Path(p).is_file() for p in written["pending"][:2])
    halves = commit_shard_pair(written)
    assert halves == whole and "pending" not in halves
    assert (tmp_path / "h.parquet").read_bytes() == b"parquet bytes"
    assert (tmp_path / "h.mcap").read_bytes() == b"mcap"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["h.mcap", "h.parquet", "w.mcap",
                                                           "w.parquet"]
    gone = write_shard_temporaries(tmp_path / "g.parquet", tmp_path / "g.mcap", pq, mc)
    Path(gone["pending"][1]).unlink()           # its MCAP temporary lost: fsync fails
    with pytest.raises(OSError):
        commit_shard_pair(gone)
    assert not any(p.name.startswith((".g.", "g.")) for p in tmp_path.iterdir())


def test_atomic_write_keeps_the_suffix_and_cleans_up(tmp_path):
    """synth.files.atomic_write: writers that read the format from the suffix get it; a
    failure keeps the old file and leaves no temporary."""
    from synth.files import atomic_write

    seen = []
    target = tmp_path / "fig.png"
    atomic_write(target, lambda tmp: (seen.append(tmp.suffix), tmp.write_bytes(b"new")))
    assert seen == [".png"] and target.read_bytes() == b"new"

    def boom(tmp):
        tmp.write_bytes(b"partial")
        raise ValueError("writer failed")

    with pytest.raises(ValueError, match="writer failed"):
        atomic_write(target, boom)
    assert target.read_bytes() == b"new" and [p.name for p in tmp_path.iterdir()] == ["fig.png"]


def test_dask_jobs_get_absolute_paths(tmp_path, monkeypatch):
    """A relative OUT reaches the workers absolute (they resolve paths in their own folder)."""
    import synth.dataset.execute as ex

    seen = []

    def fake_dask(jobs, address):
        seen.extend(j.out_dir for j in jobs)
        return (ex.run_shard(j) for j in jobs)

    monkeypatch.setattr(ex, "_run_dask", fake_dask)
    monkeypatch.chdir(tmp_path)
    generate(loads_spec(SPEC), "rel", simulate=doubles.fake_simulate, scheduler="tcp://x:1")
    assert seen and all(Path(d).is_absolute() and Path(d) == tmp_path / "rel" for d in seen)


@pytest.mark.parametrize("umask", [0o022, 0o077, 0o002])
def test_atomic_writes_respect_the_umask_like_the_shards(tmp_path, umask):
    """Files of atomic_write get mode 0666 less the umask, as the shards do (not 0600)."""
    import stat

    from synth.files import atomic_write_text

    old = os.umask(umask)
    try:
        atomic_write_text(tmp_path / "report.json", "{}")
        write_shard_pair(tmp_path / "a.parquet", tmp_path / "a.mcap",
                         lambda tmp: tmp.write_bytes(b"pq"), lambda tmp: tmp.write_bytes(b"m"))
    finally:
        os.umask(old)
    modes = {p.name: stat.S_IMODE(p.stat().st_mode) for p in tmp_path.iterdir()}
    assert modes == dict.fromkeys(["report.json", "a.parquet", "a.mcap"], 0o666 & ~umask)


PHYSICS_SPEC = """
[dataset]
seed = 5
design = "grid"
records_per_shard = 3
[parameters]
crack_level_pct = [0, 30]
crack_angle_deg = [20]
limiting_line = ["mll"]
rpm = [1000, 1500]
torque_nm = [8, 16]
snr_db = ["none"]
duration_s = [0.1]
fs_hz = [25600]
[output]
mcap_block = 256
"""


def test_physics_shards_with_shared_tvms_give_the_bytes_of_one_worker(tmp_path):
    """The physics chain on two workers: the tooth states several shards share are computed
    by the command shard by shard as the jobs go out (SharedStiffness.attach) and the
    command commits the shards the workers wrote; the files equal one worker's, which
    shares nothing and commits where it writes."""
    from synth.dataset.execute import shared_stiffness

    spec = loads_spec(PHYSICS_SPEC)
    scenarios = spec.scenarios()
    shared = shared_stiffness(scenarios, spec.records_per_shard, simulate_scenario, 2)
    assert shared is not None and shared.shared          # the test exercises the sharing
    one = generate(spec, tmp_path / "one", workers=1)
    two = generate(spec, tmp_path / "two", workers=2)
    assert one["workers"] == 1 and two["workers"] == 2 and two["shards_written"] == 3
    assert tree_bytes(tmp_path / "one") == tree_bytes(tmp_path / "two")
    assert not [p for p in (tmp_path / "two").rglob("*.tmp")]


def test_shared_curves_are_attached_job_by_job(tmp_path):
    """SharedStiffness.attach computes a job's shared curves only when that job is handed
    out, each curve once, and gives every job the curves of its own shared states (those
    of periodic_stiffness)."""
    import pickle

    import synth.dataset.execute as ex
    from synth.chain import periodic_stiffness

    spec = loads_spec(PHYSICS_SPEC)
    scenarios, per = spec.scenarios(), spec.records_per_shard
    shared = ex.shared_stiffness(scenarios, per, simulate_scenario, 2)
    template = ex.ShardJob(str(tmp_path), "", (), spec.channels, {}, 256, 10**9, "zstd",
                           simulate_scenario)
    jobs = [ex.replace(template, name=f"part-{k}", scenarios=tuple(scenarios[i:i + per]))
            for k, i in enumerate(range(0, len(scenarios), per))]
    asked = []
    real = ex.stiffness_curves

    def counted(keys):
        asked.append(list(keys))
        return real(keys)

    ex.stiffness_curves = counted
    try:
        handed = shared.attach(jobs)
        first = next(handed)
        # only the first job's curves so far (of 3 shards' states)
        assert asked and set(asked[0]) <= set(shared.keys[first.scenarios[0].index])
        assert len(asked) == 1 and len(asked[0]) < len(shared.shared)
        rest = list(handed)
    finally:
        ex.stiffness_curves = real
    flat = [k for keys in asked for k in keys]
    assert len(flat) == len(set(flat)) == len(shared.shared)
    for job in [first, *rest]:
        own = set(shared.keys[job.scenarios[0].index]) & set(shared.shared)
        assert {k for k, _ in job.stiffness} == own
        for key, curve in job.stiffness:
            assert pickle.dumps(curve) == pickle.dumps(periodic_stiffness(*key))
