"""`homatt verify` on a real dask LocalCluster: checks, outputs, and kill-and-resume determinism."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

pd = pytest.importorskip("pandas")
pytest.importorskip("pyarrow")
pytest.importorskip("distributed")

from homatt.studies.verify import replay_sample, run_verification, sample_initial_errors, summary_lines  # noqa: E402

ARGS = dict(samples=3000, chunk_size=250, seed=7, omega_max=5.0)


@pytest.fixture(scope="module")
def full_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("verify-full")
    summary = run_verification(out=out, workers=2, progress=False, **ARGS)
    return out, summary


def read_chunks(out):
    files = sorted((out / "chunks").glob("chunk-*.parquet"))
    return pd.concat([pd.read_parquet(f) for f in files], ignore_index=True), files


def test_sampling_covers_ball_and_shell():
    rng = np.random.default_rng(0)
    xi, shell = sample_initial_errors(rng, 20000, 5.0)
    r = np.linalg.norm(xi[:, :3], axis=1)
    assert r.max() <= np.pi and np.all(r[shell] >= np.pi - 1e-3)
    assert 0.08 < shell.mean() < 0.12
    inner = r[~shell]
    assert abs(np.mean(inner <= np.pi / 2) - 1 / 8) < 0.01  # uniform in the ball: P(r <= pi/2) = 1/8
    assert np.linalg.norm(xi[:, 3:], axis=1).max() <= 5.0


def test_theorem3_holds_on_all_samples(full_run):
    out, s = full_run
    assert s["samples"] == 3000 and s["converged"] == 3000
    assert s["violations_time"] == 0 and s["violations_norm_increase"] == 0
    assert 0 < s["worst_ratio_time_over_bound"] < 1
    assert s["samples_with_jumps"] > 0 and s["worst_jump_ratio"] <= 1.0
    for name in ("summary.json", "settings.json", "violations.csv", "ratio_histogram.png"):
        assert (out / name).exists()
    df, files = read_chunks(out)
    assert len(files) == 12
    np.testing.assert_array_equal(df["sample"].to_numpy(), np.arange(3000))


def test_replay_reproduces_a_sample(full_run):
    out, _ = full_run
    df, _ = read_chunks(out)
    k = int(df["converged_time"].idxmax())
    res = replay_sample(out, int(df.loc[k, "sample"]))
    np.testing.assert_allclose(res.xi[0], df.loc[k, [c for c in df.columns if c.startswith("xi0_")]].to_numpy(dtype=float), atol=1e-12)
    # the replay runs the same engine on the same grid: the same step, not merely a close one
    assert res.first_time_below(1e-5) == df.loc[k, "converged_time"]


@pytest.mark.slow
def test_killed_run_resumes_bit_identically(full_run, tmp_path):
    out_full, _ = full_run
    out = tmp_path / "verify-killed"
    cmd = [sys.executable, "-m", "homatt.cli", "verify", "--samples", "3000", "--chunk-size", "250", "--seed", "7",
           "--omega-max", "5", "--workers", "2", "--out", str(out), "--quiet"]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 240
        while time.time() < deadline:
            done = list((out / "chunks").glob("chunk-*.parquet")) if (out / "chunks").exists() else []
            if len(done) >= 2 or proc.poll() is not None:
                break
            time.sleep(0.05)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    partial = sorted((out / "chunks").glob("chunk-*.parquet"))
    assert 1 <= len(partial) < 12, "the run should have been killed midway"
    summary = run_verification(out=out, workers=2, progress=False, **ARGS)
    assert not list((out / "chunks").glob("*.tmp-*"))  # half-written chunks of the killed run removed
    assert summary["samples"] == 3000
    a, _ = read_chunks(out)
    b, _ = read_chunks(out_full)
    pd.testing.assert_frame_equal(a, b, check_exact=True)


def test_resumed_run_keeps_the_compute_time(full_run):
    """Re-running a finished verification reuses every chunk and reports the time the chunks
    cost, with this run's own time beside it (not "in 0.0 s")."""
    out, s = full_run
    again = run_verification(out=out, workers=2, progress=False, **ARGS)
    assert again["chunks_reused"] == 12 and again["samples"] == 3000
    assert again["wall_time_s"] == pytest.approx(s["wall_time_s"], rel=1e-12) and s["wall_time_s"] > 0.5
    assert again["this_run_s"] < 0.5 * s["wall_time_s"]
    line = summary_lines(again, out)[0]
    assert f"in {s['wall_time_s']:.1f} s (" in line and "this resumed run" in line


def test_other_arguments_refused_in_same_dir(full_run):
    out, _ = full_run
    with pytest.raises(ValueError, match="other arguments"):
        run_verification(out=out, samples=100, chunk_size=50, progress=False)


def test_verify_argument_validation(tmp_path):
    with pytest.raises(ValueError, match="samples"):
        run_verification(samples=0, out=tmp_path)
    with pytest.raises(ValueError, match="controller"):
        run_verification(samples=10, out=tmp_path, controller="u_3")


def _copy_run(src, dst):
    import shutil

    shutil.copytree(src, dst)
    return dst


@pytest.mark.parametrize("damage", ["truncate", "flip", "delete_checksum"])
def test_damaged_chunk_is_reported_and_recomputed_bit_identically(full_run, tmp_path, damage):
    out_full, _ = full_run
    out = _copy_run(out_full, tmp_path / "damaged")
    chunk = out / "chunks" / "chunk-000003.parquet"
    raw = chunk.read_bytes()
    if damage == "truncate":
        chunk.write_bytes(raw[: len(raw) // 2])
    elif damage == "flip":
        chunk.write_bytes(raw[:100] + bytes([raw[100] ^ 0xFF]) + raw[101:])
    else:
        chunk.with_suffix(".sha256").unlink()
    summary = run_verification(out=out, workers=1, progress=False, **ARGS)
    assert [r["chunk"] for r in summary["chunks_recomputed"]] == [3]
    assert summary["chunks_reused"] == 11
    a, _ = read_chunks(out)
    b, _ = read_chunks(out_full)
    pd.testing.assert_frame_equal(a, b, check_exact=True)
    assert chunk.read_bytes() == raw


def test_a_second_run_on_a_folder_in_use_is_refused(full_run, tmp_path):
    import json
    import socket

    from homatt.errors import RunLockedError

    out = _copy_run(full_run[0], tmp_path / "busy")
    holder = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        (out / ".homatt.lock").write_text(json.dumps({"host": socket.gethostname(), "pid": holder.pid}))
        before = sorted(p.name for p in (out / "chunks").iterdir())
        with pytest.raises(RunLockedError, match="in use by another run"):
            run_verification(out=out, workers=1, progress=False, **ARGS)
        assert sorted(p.name for p in (out / "chunks").iterdir()) == before  # nothing touched
    finally:
        holder.kill()
        holder.wait()
    # the holder is gone: its lock is stale and the next run takes it over
    summary = run_verification(out=out, workers=1, progress=False, **ARGS)
    assert summary["chunks_reused"] == 12 and not (out / ".homatt.lock").exists()


@pytest.mark.slow
def test_concurrent_cli_runs_one_refused_with_one_line(tmp_path):
    out = tmp_path / "race"
    cmd = [sys.executable, "-m", "homatt.cli", "verify", "--samples", "2000", "--chunk-size", "250", "--workers", "1",
           "--out", str(out), "--quiet"]
    first = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.time() + 120
        while not (out / ".homatt.lock").exists() and time.time() < deadline:
            time.sleep(0.02)
        second = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    finally:
        out1, err1 = first.communicate(timeout=300)
    assert second.returncode == 2
    lines = [ln for ln in second.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "in use by another run" in lines[0] and "Traceback" not in second.stderr
    assert first.returncode == 0, err1
    assert "2000 samples" in out1


@pytest.mark.slow
def test_unreachable_scheduler_fails_within_its_timeout(tmp_path):
    from homatt.errors import SchedulerUnreachableError

    t0 = time.perf_counter()
    with pytest.raises(SchedulerUnreachableError, match="scheduler"):
        run_verification(samples=10, out=tmp_path / "v", progress=False, scheduler="tcp://127.0.0.1:9",
                         scheduler_timeout=2.0)
    assert time.perf_counter() - t0 < 30  # 2 s asked; generous for a loaded machine, far below dask's 30 s
    proc = subprocess.run([sys.executable, "-m", "homatt.cli", "verify", "--samples", "10", "--out", str(tmp_path / "w"),
                           "--scheduler", "tcp://127.0.0.1:9", "--scheduler-timeout", "2", "--quiet"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert len([ln for ln in proc.stderr.splitlines() if ln.strip()]) == 1


@pytest.mark.slow
def test_verify_checks_a_saved_vehicle_design(tmp_path):
    """`homatt verify --design`: the design's body and set, its settling and torque bounds checked
    on every sample (the set's corners first), replayable."""
    import math

    from homatt.design.vehicle_design import design_for_vehicle, set_samples

    vd = design_for_vehicle([0.02, 0.025, 0.03], 0.01, math.radians(90), 0.05, mu=-1 / 3)  # one degree: CI time
    path = tmp_path / "sat.json"
    vd.save(path)
    s = run_verification(samples=400, chunk_size=200, out=tmp_path / "v", workers=2, progress=False, design=path)
    assert s["samples"] == 400 and s["converged"] == 400
    assert s["violations_time"] == 0 and s["violations_torque"] == 0 and s["violations_norm_increase"] == 0
    assert all(p <= b for p, b in zip(s["peak_torque"], vd.guarantee.torque_bound))
    assert 0 < s["worst_ratio_time_over_bound"] < 1
    df, _ = read_chunks(tmp_path / "v")
    corners = set_samples(vd.specs, 0)
    first = df.sort_values("sample").iloc[:len(corners)]
    np.testing.assert_array_equal(first[[f"xi0_{n}" for n in ("theta_x", "theta_y", "theta_z", "omega_x", "omega_y",
                                                              "omega_z")]].to_numpy(), corners)
    theta = np.linalg.norm(df[["xi0_theta_x", "xi0_theta_y", "xi0_theta_z"]].to_numpy(), axis=1)
    assert theta.max() <= math.radians(90) * (1 + 1e-12)
    res = replay_sample(tmp_path / "v", 0)
    assert res.first_time_below(1e-5) == df.sort_values("sample").iloc[0]["converged_time"]


@pytest.mark.slow
def test_verify_runs_lees_controller(tmp_path):
    """`homatt verify --controller lee`: no settling bound of the paper's, so every sample must
    converge (to 1e-3: its held feed-forward floor on the paper's trajectory is ~1e-4) within 20 s."""
    import socket
    import warnings

    held = socket.socket()  # another cluster's dashboard port: homatt's cluster must not mind
    try:
        held.bind(("127.0.0.1", 8787))
        held.listen()
    except OSError:
        pass  # already taken, which is the case tested
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        s = run_verification(samples=120, chunk_size=60, out=tmp_path / "lee", controller="lee", workers=2,
                             progress=False, tolerance=1e-3)
    held.close()
    assert not [w for w in seen if "in use" in str(w.message)], [str(w.message) for w in seen]
    assert s["samples"] == 120 and s["converged"] == 120 and s["violations_time"] == 0
    assert s["worst_ratio_time_over_bound"] is None
    from homatt.studies.verify import summary_lines

    assert "no settling bound" in summary_lines(s, tmp_path)[1]
