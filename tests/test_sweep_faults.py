"""Sweeps under faults: dead workers, signals, a replaced or damaged results file, a full disk,
a second writer, another spec's file, a Dask scheduler without workers, old result files."""

import errno
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from vehsim.sweep import SweepStore, parse_spec, read_results, run_case, run_sweep
from vehsim.sweep import runner as runner_module
from vehsim.sweep import store as store_module
from vehsim.sweep.store import ResultsFileError, SpecMismatchError, StoreLockedError

SPEC = """
[sweep]
name = "void"
kind = "tire"
[base]
"tire.model" = "single"
"operating.points" = 41
[grid]
"snow.type" = ["D1", "D7"]
"geometry.void_ratio" = [0.1, 0.25, 0.4]
"""

SLOW_SPEC = """
[sweep]
name = "slow"
kind = "tire"
[base]
"tire.model" = "multi"
"operating.points" = 120001
[grid]
"snow.type" = ["D0", "D3", "D7", "D14"]
"geometry.void_ratio" = [0.1, 0.15, 0.2, 0.25, 0.3, 0.35]
"""


# -- case functions run in spawned workers (importable from this module) -------------------------
def crash_on_case_1(case):
    if case.index == 1:
        os.kill(os.getpid(), signal.SIGKILL)          # a native crash / an OOM kill
    return run_case(case)


def crash_batch_with_case_1(cases):
    if any(c.index == 1 for c in cases):
        os.kill(os.getpid(), signal.SIGKILL)
    return [run_case(c) for c in cases]


def metrics_by_key(path):
    return {c.key: c.metrics for c in read_results(path)}


@pytest.mark.parametrize("batch", [1, 3])
def test_a_dead_worker_costs_one_case_recorded_with_the_reason(tmp_path, monkeypatch, batch):
    monkeypatch.setattr(runner_module, "run_case", crash_on_case_1)
    monkeypatch.setattr(runner_module, "run_cases", crash_batch_with_case_1)
    spec = parse_spec(SPEC)
    out = tmp_path / "r.h5"
    report = run_sweep(spec, out, workers=2, progress=False, batch_size=batch)
    assert report.backend == "local-process"
    assert (report.done, report.failed, report.not_run) == (5, 1, 0)
    failed = [c for c in read_results(out) if c.status == "failed"]
    assert [c.index for c in failed] == [1]
    assert "WorkerDied" in failed[0].error and "SIGKILL" in failed[0].error
    monkeypatch.undo()
    again = run_sweep(spec, out, workers=1, progress=False)
    assert (again.ran, again.done) == (1, 6)


def _children(pid):
    out = []
    for status in Path("/proc").glob("[0-9]*/status"):
        try:
            text = status.read_text()
        except OSError:
            continue
        if f"\nPPid:\t{pid}\n" in text:
            out.append(int(status.parent.name))
    return out


def _alive(pid):
    try:
        return Path(f"/proc/{pid}/status").read_text().find("State:\tZ") < 0
    except OSError:
        return False


def committed(path):
    try:
        # locking=False, as the store opens it: a handle with HDF5's file locking on, open in this
        # process while the sweep reads the file, makes that read fail (test below)
        with h5py.File(path, "r", locking=False) as f:
            return len(f["cases/key"]) if "cases/key" in f else 0
    except (OSError, KeyError):
        return 0


def _start_slow_sweep(tmp_path, **popen):
    spec_path = tmp_path / "slow.toml"
    spec_path.write_text(SLOW_SPEC)
    out = tmp_path / "r.h5"
    cmd = [sys.executable, "-m", "vehsim", "sweep", str(spec_path), "--out", str(out), "--workers", "2",
           "--flush-every", "0", "--no-progress"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **popen)
    deadline = time.monotonic() + 60
    while committed(out) < 2 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    assert proc.poll() is None, proc.communicate()
    workers = _children(proc.pid)
    return proc, out, workers, cmd


def _wait_gone(pids, timeout=10.0):
    deadline = time.monotonic() + timeout
    while any(_alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.05)
    return [p for p in pids if _alive(p)]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize("how", ["SIGTERM", "SIGINT to the group"])
def test_signal_commits_and_prints_one_line_and_the_workers_end(tmp_path, how):
    proc, out, workers, cmd = _start_slow_sweep(tmp_path, start_new_session=True)
    assert len(workers) >= 2
    if how == "SIGTERM":
        proc.send_signal(signal.SIGTERM)
    else:                                             # Ctrl-C in a terminal: the whole group
        os.killpg(proc.pid, signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == (143 if how == "SIGTERM" else 130), stderr
    kept = committed(out)
    assert stderr.strip() == f"interrupted: {kept} of 24 cases kept; run the same command to resume"
    assert "Traceback" not in stderr + stdout
    assert not _wait_gone(workers), "workers outlived the sweep"
    assert not (tmp_path / "r.h5.journal").exists()
    assert not list(tmp_path.glob(".r.h5.tmp*"))


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_workers_die_with_a_killed_parent(tmp_path):
    proc, out, workers, cmd = _start_slow_sweep(tmp_path, start_new_session=True)
    assert len(workers) >= 2
    proc.kill()                                       # SIGKILL to the main process only
    proc.communicate(timeout=30)
    assert not _wait_gone(workers), "workers outlived a killed sweep"


def test_a_replaced_results_file_stops_the_writer_and_the_rerun_completes(tmp_path, monkeypatch, capsys):
    """Someone restores an older copy mid-run: the writer refuses to write over it (exit 2, one line),
    and the next run adds what the copy lacks; exit 0 only when every case is done."""
    from vehsim.cli import main

    spec_path = tmp_path / "s.toml"
    spec_path.write_text(SPEC)
    out = tmp_path / "r.h5"
    spec = parse_spec(SPEC)
    run_sweep(parse_spec(SPEC.replace('["D1", "D7"]', '["D1"]')), out, workers=1, progress=False)
    shutil.copy(out, tmp_path / "old.h5")
    real = store_module.SweepStore.add_many
    calls = []

    def add_then_restore(self, pairs):
        real(self, pairs)
        calls.append(1)
        if len(calls) == 1:
            shutil.copy(tmp_path / "old.h5", tmp_path / "copy.h5")
            os.replace(tmp_path / "copy.h5", out)     # the older copy is back

    monkeypatch.setattr(store_module.SweepStore, "add_many", add_then_restore)
    assert main(["sweep", str(spec_path), "--out", str(out), "--workers", "1", "--no-progress",
                 "--flush-every", "0"]) == 2
    err = capsys.readouterr().err
    assert "was deleted or replaced by another program" in err and "Traceback" not in err
    assert err.count("\n") == 1
    monkeypatch.undo()
    assert main(["sweep", str(spec_path), "--out", str(out), "--workers", "1", "--no-progress"]) == 0
    assert {c.key for c in read_results(out)} == {c.key for c in spec.cases}


def test_exit_status_is_nonzero_unless_every_case_is_done(tmp_path, monkeypatch, capsys):
    from vehsim.cli import main

    spec_path = tmp_path / "s.toml"
    spec_path.write_text(SPEC)
    real = runner_module.plan_tasks
    monkeypatch.setattr(runner_module, "plan_tasks", lambda *a, **k: real(*a, **k)[:4])   # two never run
    assert main(["sweep", str(spec_path), "--out", str(tmp_path / "r.h5"), "--workers", "1", "--no-progress"]) == 1
    assert "2 not run" in capsys.readouterr().out


def test_the_lock_is_on_the_file_not_on_a_path_name(tmp_path):
    out = tmp_path / "r.h5"
    link = tmp_path / "link.h5"
    with SweepStore(out) as store:
        link.symlink_to(out)
        with pytest.raises(StoreLockedError, match="another sweep is writing"):
            SweepStore(link).open()
        store.set_spec(parse_spec(SPEC))
        store.commit()                                # a new version of the file keeps the lock
        with pytest.raises(StoreLockedError):
            SweepStore(out).open()
        assert not list(tmp_path.glob("*.lock"))      # nothing to delete that would let a second writer in
    with SweepStore(link) as store:                   # released with the writer; the link is followed
        assert store.path == out.resolve()
    assert link.is_symlink()


def test_a_refused_file_is_untouched_and_nothing_is_left_next_to_it(tmp_path):
    csv = tmp_path / "measurements.csv"
    csv.write_text("test,tire\n1,nordic\n")
    before = csv.read_bytes()
    with pytest.raises(ResultsFileError, match="not a readable HDF5 file"):
        run_sweep(parse_spec(SPEC), csv, workers=1, progress=False)
    assert csv.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == ["measurements.csv"]
    with pytest.raises(ResultsFileError, match="is a folder"):
        run_sweep(parse_spec(SPEC), tmp_path, workers=1, progress=False)


def _flip_metric(path, row, name):
    with h5py.File(path, "r+") as f:
        ds = f[f"metrics/{name}"]
        ds[row] = ds[row] * 2                         # one flipped exponent bit: x -> 2x


def test_a_damaged_case_is_named_on_read_and_rerun_on_resume(tmp_path):
    spec = parse_spec(SPEC)
    out = tmp_path / "r.h5"
    run_sweep(spec, out, workers=1, progress=False)
    good = metrics_by_key(out)
    with h5py.File(out, "r") as f:
        keys = list(f["cases/key"].asstr()[()])
        index = int(f["cases/index"][keys.index(spec.cases[3].key)])
    _flip_metric(out, keys.index(spec.cases[3].key), "peak_braking_force_N")
    with pytest.raises(ResultsFileError, match=f"case {index + 1} .*fails its checksum"):
        read_results(out)
    report = run_sweep(spec, out, workers=1, progress=False)
    assert report.ran == 1 and report.done == 6
    assert any("fail their checksum" in w and f"case {index + 1}" in w for w in report.warnings)
    assert metrics_by_key(out) == good
    assert "failed its checksum" in next(c for c in read_results(out) if c.key == spec.cases[3].key).previous_error
    # a damaged key: the row can no longer be matched to its case; it is kept as a failed record
    with h5py.File(out, "r+") as f:
        f["cases/key"][0] = "0" * 20
    report = run_sweep(spec, out, workers=1, progress=False)
    assert report.ran == 1 and report.done == 6
    stored = read_results(out)                        # readable again
    assert {c.key for c in stored if c.status == "done"} == {c.key for c in spec.cases}
    assert [c.key for c in stored if c.status == "failed"] == ["0" * 20]


def test_a_results_file_held_open_elsewhere_is_not_called_damaged(tmp_path):
    """A handle of the results file with HDF5's file locking on (``h5py.File(path)`` in a notebook)
    makes HDF5 refuse vehsim's own open in the same process. Reading or resuming then says so and
    what to do; it must not call the file damaged and advise moving it away (issue 19's CI met this
    as a race between a test's reader and a sweep). Once the handle is closed, everything is there."""
    spec = parse_spec(SPEC)
    out = tmp_path / "r.h5"
    run_sweep(spec, out, workers=1, progress=False)
    good = metrics_by_key(out)
    errors = []
    with h5py.File(out, "r"):                          # locking on: h5py's default
        for action in (lambda: read_results(out), lambda: run_sweep(spec, out, workers=1, progress=False)):
            with pytest.raises(ResultsFileError) as info:
                action()
            errors.append(str(info.value))
    for text in errors:
        assert str(out) in text and "open elsewhere with HDF5 file locking" in text and "close that handle" in text
        assert "damaged" not in text and "move it away" not in text and "choose another" not in text
    assert metrics_by_key(out) == good
    assert run_sweep(spec, out, workers=1, progress=False).ran == 0


def test_random_damage_gives_one_clear_error_naming_the_file(tmp_path):
    spec = parse_spec(SPEC)
    out = tmp_path / "r.h5"
    run_sweep(spec, out, workers=1, progress=False)
    data = bytearray(out.read_bytes())
    rng = np.random.default_rng(7)
    for trial in range(20):
        damaged = bytearray(data)
        for pos in rng.integers(0, len(data), 8):
            damaged[pos] ^= 1 << int(rng.integers(0, 8))
        path = tmp_path / f"d{trial}.h5"
        path.write_bytes(bytes(damaged))
        try:
            cases = read_results(path)
        except ResultsFileError as exc:
            assert str(path) in str(exc)
        else:                                         # the flips hit unused bytes: the data is intact
            assert {c.key: c.metrics for c in cases} == metrics_by_key(out)


def test_a_damaged_journal_record_is_reported_and_its_case_rerun(tmp_path):
    spec = parse_spec(SPEC)
    out = tmp_path / "r.h5"
    store = SweepStore(out, flush_interval_s=1e9).open()
    store.set_spec(spec)
    store.add_many([(c, run_case(c)) for c in spec.cases[:3]])
    segment = store._segment
    store._release()                                  # killed before the commit
    data = bytearray(segment.read_bytes())
    data[len(data) // 2] ^= 0xFF                      # damage the second record
    segment.write_bytes(bytes(data))
    report = run_sweep(spec, out, workers=1, progress=False)
    assert report.done == 6 and report.ran == 5       # the first record was recovered
    assert any("fails its CRC" in w for w in report.warnings)


@pytest.mark.parametrize("where", ["commit", "journal"])
def test_disk_full_is_one_line_and_leaves_no_temp_file(tmp_path, monkeypatch, capsys, where):
    from vehsim.cli import main

    spec_path = tmp_path / "s.toml"
    spec_path.write_text(SPEC)
    out = tmp_path / "r.h5"
    run_sweep(parse_spec(SPEC.replace('["D1", "D7"]', '["D1"]')), out, workers=1, progress=False)
    before = metrics_by_key(out)

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    if where == "commit":
        monkeypatch.setattr(store_module.os, "fsync", full)
    else:
        monkeypatch.setattr(store_module.SweepStore, "_segment_write", full)
    assert main(["sweep", str(spec_path), "--out", str(out), "--workers", "1", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "No space left on device" in err and "run the same command to resume" in err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert metrics_by_key(out) == before              # the committed cases are intact
    assert not list(tmp_path.glob(".r.h5.tmp*"))
    monkeypatch.undo()
    assert main(["sweep", str(spec_path), "--out", str(out), "--workers", "1", "--no-progress"]) == 0


def test_another_specs_file_is_refused_unless_append(tmp_path):
    out = tmp_path / "r.h5"
    run_sweep(parse_spec(SPEC), out, workers=1, progress=False)
    other = parse_spec(SPEC.replace('name = "void"', 'name = "depth"').replace(
        '"geometry.void_ratio" = [0.1, 0.25, 0.4]', '"snow.depth_m" = [0.02, 0.05]'))
    before = out.read_bytes()
    with pytest.raises(SpecMismatchError, match="sweep 'void', not of this spec's sweep 'depth'.*--append"):
        run_sweep(other, out, workers=1, progress=False)
    assert out.read_bytes() == before                 # untouched
    report = run_sweep(other, out, workers=1, progress=False, append=True)
    assert (report.total, report.done) == (4, 4)
    assert len(read_results(out)) == 10
    with h5py.File(out, "r") as f:
        assert json.loads(f.attrs["specs_json"]) == ["void", "depth"]


def test_a_series_typo_fails_at_load():
    from vehsim.sweep import SpecError
    text = ('[sweep]\nkind = "maneuver"\n[base]\n"maneuver.name" = "sine-steer"\n[grid]\n'
            '"snow.type" = ["D0"]\n[output]\nseries = ["yaw_rat"]\n')
    with pytest.raises(SpecError, match="series 'yaw_rat' is not a recorded signal; did you mean 'yaw_rate'"):
        parse_spec(text)


def test_a_dask_scheduler_without_workers_is_one_line(tmp_path, monkeypatch):
    distributed = pytest.importorskip("distributed")
    from vehsim.sweep.runner import SweepAborted

    monkeypatch.setattr(runner_module, "DASK_WORKER_TIMEOUT_S", 0.5)
    with distributed.LocalCluster(n_workers=0, processes=False, dashboard_address=None) as cluster:
        with pytest.raises(SweepAborted, match="has no workers .*dask worker"):
            run_sweep(parse_spec(SPEC), tmp_path / "r.h5", scheduler=cluster.scheduler_address, progress=False)
    assert not (tmp_path / "r.h5").exists()


def test_an_unreachable_dask_scheduler_is_one_line(tmp_path, capsys, monkeypatch):
    pytest.importorskip("distributed")
    from vehsim.cli import main

    monkeypatch.setattr(runner_module, "DASK_CONNECT_TIMEOUT_S", 1.0)
    spec_path = tmp_path / "s.toml"
    spec_path.write_text(SPEC)
    assert main(["sweep", str(spec_path), "--out", str(tmp_path / "r.h5"), "--scheduler", "tcp://127.0.0.1:9",
                 "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "cannot reach the Dask scheduler" in err and err.count("\n") == 1
    assert not (tmp_path / "r.h5").exists()


def _write_format_1(path, spec, results):
    """A results file as vehsim wrote it before format 2 (one group per case)."""
    with h5py.File(path, "w") as f:
        f.attrs.update(format="vehsim-sweep", format_version=1, sweep_name=spec.name, kind=spec.kind,
                       spec_toml=spec.source)
        cases = f.create_group("cases")
        for case, result in zip(spec.cases, results):
            g = cases.create_group(case.key)
            g.attrs.update(index=case.index, kind=case.kind, status=result.status, params_json=case.params_json(),
                           error=result.error, traceback="", elapsed_s=result.elapsed_s, worker="w",
                           finished_utc="", attempts=1, previous_error="")
            m = g.create_group("metrics")
            for name, value in result.metrics.items():
                m.create_dataset(name, data=np.float64(value)).attrs["unit"] = result.units[name]


def test_a_format_1_file_is_read_and_upgraded_on_resume(tmp_path):
    spec = parse_spec(SPEC)
    results = [run_case(c) for c in spec.cases[:4]]
    out = tmp_path / "old.h5"
    _write_format_1(out, spec, results)
    assert {c.key: c.metrics for c in read_results(out)} == {r.key: r.metrics for r in results}
    other = parse_spec(SPEC.replace('name = "void"', 'name = "other"'))
    before = out.read_bytes()
    with pytest.raises(SpecMismatchError, match="sweep 'void'"):
        run_sweep(other, out, workers=1, progress=False)
    assert out.read_bytes() == before                 # refused before anything changed
    report = run_sweep(spec, out, workers=1, progress=False)
    assert (report.skipped, report.ran, report.done) == (4, 2, 6)
    with h5py.File(out, "r") as f:
        assert f.attrs["format_version"] == 2
    assert {c.key: c.metrics for c in read_results(out)} == {c.key: run_case(c).metrics for c in spec.cases}


def _free_port():
    import socket
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_for_listener(host, port, process, timeout_s=60.0):
    """Block until ``process`` accepts TCP connections on ``host:port`` (the test's 2 s connect timeout is
    meant for the killed scheduler, not for a scheduler still starting on a busy machine)."""
    import socket
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        assert process.poll() is None, "the Dask scheduler exited before it listened"
        try:
            with socket.create_connection((host, port), timeout=0.5):
                return
        except OSError:
            time.sleep(0.1)
    raise AssertionError(f"the Dask scheduler did not listen on {host}:{port} within {timeout_s} s")


def test_a_killed_dask_scheduler_is_one_line_and_records_nothing_bogus(tmp_path, monkeypatch, capsys):
    pytest.importorskip("distributed")
    from vehsim.cli import main

    monkeypatch.setattr(runner_module, "DASK_CONNECT_TIMEOUT_S", 2.0)     # also the reconnection timeout
    # the subject is the scheduler's death, not how fast a worker starts: on a machine at load 9-10 the
    # worker process (importing distributed and vehsim) took over the sweep's 60 s to join (twice, issue 19)
    monkeypatch.setattr(runner_module, "DASK_WORKER_TIMEOUT_S", 300.0)
    address = f"tcp://127.0.0.1:{_free_port()}"
    port = address.rsplit(":", 1)[1]
    scheduler = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                                  "--port", port, "--no-dashboard"], stdout=subprocess.DEVNULL,
                                 stderr=subprocess.DEVNULL)
    worker = None
    spec_path = tmp_path / "slow.toml"
    spec_path.write_text(SLOW_SPEC)
    out = tmp_path / "r.h5"
    try:
        import threading

        _wait_for_listener("127.0.0.1", int(port), scheduler)   # a loaded machine starts it in > 2 s
        # the worker only once the scheduler listens: its 5 s death timeout (which ends it after the kill)
        # would otherwise end it while a loaded machine still starts the scheduler
        worker = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1",
                                   "--no-dashboard", "--death-timeout", "5"], stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL)

        def kill_when_started():
            deadline = time.monotonic() + 300
            while committed(out) < 1 and time.monotonic() < deadline:
                time.sleep(0.05)
            scheduler.kill()

        killer = threading.Thread(target=kill_when_started, daemon=True)
        killer.start()
        rc = main(["sweep", str(spec_path), "--out", str(out), "--scheduler", address, "--no-progress",
                   "--flush-every", "0"])
        killer.join()
    finally:
        scheduler.kill()
        scheduler.wait()
        if worker is not None:
            worker.kill()
            worker.wait()
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith("vehsim: error: lost the Dask scheduler at") and err.count("\n") == 1, err
    stored = read_results(out)
    assert 1 <= len(stored) < 24
    assert all(c.status == "done" and c.attempts == 1 and not c.previous_error for c in stored)


def test_a_summary_path_that_is_a_file_is_refused_before_any_case_runs(tmp_path, capsys):
    from vehsim.cli import main
    spec_path = tmp_path / "s.toml"
    spec_path.write_text(SPEC)
    afile = tmp_path / "afile"
    afile.write_text("mine")
    assert main(["sweep", str(spec_path), "--out", str(tmp_path / "r.h5"), "--summary", str(afile),
                 "--no-progress"]) == 2
    assert "is a file; give a folder" in capsys.readouterr().err
    assert afile.read_text() == "mine" and not (tmp_path / "r.h5").exists()


def test_an_unguarded_script_stops_with_the_hint_and_leaves_no_file(tmp_path):
    """Workers import the main script; without the __main__ guard they would start the sweep
    again (old behaviour: a hang or an endless spawn). Now: one clear error, nothing left."""
    (tmp_path / "s.toml").write_text(SPEC)
    script = tmp_path / "unguarded.py"
    script.write_text("from vehsim.sweep import load_spec, run_sweep\n"
                      "run_sweep(load_spec('s.toml'), 'r.h5', workers=2, progress=False)\n")
    proc = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert proc.returncode != 0
    assert 'if __name__ == "__main__":' in proc.stderr.strip().splitlines()[-1]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml", "unguarded.py"]


def test_series_are_checked_at_load_with_the_manoeuvres_own_states():
    text = ('[sweep]\nname = "stops"\nkind = "maneuver"\n[base]\n"maneuver.name" = "brake"\n'
            '"maneuver.mode" = "slip_control"\n[grid]\n"snow.type" = ["D0"]\n[output]\n'
            'series = ["vx", "slip_integral_FL", "Fx"]\n')
    spec = parse_spec(text)
    assert spec.series == ("vx", "slip_integral_FL", "Fx") and spec.name == "stops"
