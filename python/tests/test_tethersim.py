"""The Python module against the CLI's HDF5 files, bad input, Ctrl-C, campaigns.

Run from ctest with PYTHONPATH at the built module, TETHERSIM_BINARY and
TETHERSIM_SOURCE_DIR set."""
import os
import signal
import subprocess
import threading
import time

import h5py
import numpy as np
import pytest

import tethersim

SRC = os.environ["TETHERSIM_SOURCE_DIR"]
BIN = os.environ["TETHERSIM_BINARY"]
CLOSED = os.path.join(SRC, "cases", "paper_closed_loop.toml")


def cli_file(tmp_path, case, sets):
    out = tmp_path / "cli.h5"
    args = [BIN, "run", case, "-o", str(out)]
    for k, v in sets.items():
        args += ["--set", f"{k}={str(v).lower() if isinstance(v, bool) else v}"]
    subprocess.run(args, check=True, capture_output=True)
    return out


@pytest.mark.parametrize("sets", [
    {"simulation.t_end": 10.0},                                    # the single spring, Fig. 4
    {"simulation.t_end": 5.0, "tether.segments": 12},              # lumped, beads released at the drum
])
def test_run_equals_the_cli_file_bit_for_bit(tmp_path, sets):
    r = tethersim.run(tethersim.read_case(CLOSED, sets))
    with h5py.File(cli_file(tmp_path, CLOSED, sets), "r") as f:
        names = []
        f.visititems(lambda n, o: names.append(n) if isinstance(o, h5py.Dataset) and n != "events"
                     and not n.startswith("metrics/") else None)
        assert sorted(names) == sorted(r["series"])
        # The run file's /metrics are the run's metrics (NaN where the summary has None).
        for n, d in f["metrics"].items():
            v = r["metrics"][n]
            assert np.array_equal(d[()], np.nan if v is None else v, equal_nan=True), n
        for n in names:
            a, b = f[n][()], r["series"][n]
            assert a.shape == b.shape, n
            assert np.array_equal(a, b, equal_nan=True), n  # bit for bit, NaN padding included
            unit = f[n].attrs["units"]
            assert (unit.decode() if isinstance(unit, bytes) else unit) == r["units"][n], n
        assert len(f["events"]) == len(r["events"])
        assert f["solver"].attrs["steps"] == r["solver"]["steps"]
    assert not r["series"]["time"].flags.writeable


def test_case_keys_read_and_set_with_validation():
    c = tethersim.read_case(CLOSED)
    assert c["controller.outer_gain"] == 20.0
    assert c["platform.position"] == [150.0, 0.0, 0.0]
    assert c["target.inertia"] == [0.0, 0.0, 0.0]  # a default vector
    assert c["target.attitude"] == [1.0, 0.0, 0.0, 0.0]
    c["controller.outer_gain"] = 10.0
    assert c["controller.outer_gain"] == 10.0
    assert tethersim.unit("controller.outer_gain") == "N/(m/s)"
    with pytest.raises(ValueError, match="tether.segments.*integer in \\[1, 20000\\]"):
        c["tether.segments"] = 0
    with pytest.raises(ValueError, match="tether.segmnts"):
        tethersim.read_case(CLOSED, {"tether.segmnts": 3})
    with pytest.raises(ValueError, match="platform.mass"):
        tethersim.read_case(CLOSED, {"platform.mass": "heavy"})
    with pytest.raises(KeyError):
        c["no.such_key"]
    # One component of a vector key, as --set and the dispersions name it.
    assert c["target.velocity[0]"] == -2.0
    c["target.velocity[1]"] = 0.1
    assert c["target.velocity"] == [-2.0, 0.1, 0.0]
    assert tethersim.read_case(CLOSED, {"platform.position[0]": 160.0})["platform.position"] == [160.0, 0.0, 0.0]
    with pytest.raises(KeyError, match="component index"):
        c["target.velocity[3]"]
    with pytest.raises(KeyError, match="not a vector"):
        c["target.mass[0]"]
    with pytest.raises(ValueError, match="component index"):
        c["target.velocity[5]"] = 1.0
    with pytest.raises(ValueError, match="no such case file|cannot"):
        tethersim.read_case(os.path.join(SRC, "cases", "missing.toml"))


def test_controller_type_is_a_choice_of_laws():
    c = tethersim.read_case(CLOSED)
    assert c["controller.type"] == "double_loop"
    with pytest.raises(ValueError, match='expected one of "double_loop", "payout_brake"'):
        c["controller.type"] = "pid"
    with pytest.raises(ValueError, match="needs a brake_gain > 0"):
        c["controller.type"] = "payout_brake"
    with pytest.raises(ValueError, match='controller.brake_gain.*not of this case.s "double_loop"'):
        c["controller.brake_gain"] = 15.0
    assert c["controller.type"] == "double_loop"
    # Changing the law by an override drops the file's keys of the old one.
    b = tethersim.read_case(CLOSED, {"controller.type": "payout_brake", "controller.brake_gain": 15.0})
    assert b["controller.type"] == "payout_brake"
    assert "outer_gain" not in b.toml and "brake_gain" in b.toml


def test_keyboard_interrupt_stops_a_run_and_the_interpreter_goes_on():
    c = tethersim.read_case(CLOSED, {"controller.sample_rate_hz": 200.0, "simulation.t_end": 400.0})
    timer = threading.Timer(0.3, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    t0 = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        tethersim.run(c)
    assert time.monotonic() - t0 < 5.0  # seen within 50 ms of wall time, not at the end of 400 s
    timer.join()
    r = tethersim.run(tethersim.read_case(CLOSED, {"simulation.t_end": 1.0}))
    assert r["metrics"]["t_final_s"] == 1.0


def test_linearize_gives_numpy_matrices():
    lin = tethersim.linearize(tethersim.read_case(CLOSED))
    assert lin["A"].shape == (4, 4) and lin["B"].shape == (4, 2) and lin["C"].shape == (2, 4)
    assert lin["controllability_rank"] == 4 and lin["observability_rank"] == 4
    assert np.all(lin["poles"].real < 0)


def test_threads_run_concurrently_and_agree():
    from concurrent.futures import ThreadPoolExecutor
    cases = [tethersim.read_case(CLOSED, {"simulation.t_end": 3.0, "controller.outer_gain": g}) for g in (10.0, 20.0)]
    serial = [tethersim.run(c)["metrics"]["peak_tension_N"] for c in cases]
    with ThreadPoolExecutor(2) as pool:
        parallel = [r["metrics"]["peak_tension_N"] for r in pool.map(tethersim.run, cases)]
    assert serial == parallel


def test_sweep_writes_the_campaign_file(tmp_path):
    camp = tmp_path / "c.toml"
    camp.write_text(f'[campaign]\ncase = "{CLOSED}"\nsamples = 2\nmodels = ["single_spring"]\n'
                    'set = ["simulation.t_end=2"]\n[[dispersion]]\nkey = "target.mass"\n'
                    'distribution = "uniform"\nmin = 90.0\nmax = 110.0\n')
    s = tethersim.sweep(str(camp), str(tmp_path / "c.h5"), threads=2)
    assert s["samples"] == 2
    assert sum(s["outcomes"]["single_spring"].values()) == 2
    with h5py.File(tmp_path / "c.h5", "r") as f:
        assert f["samples/single_spring/outcome"].shape == (2,)
    with pytest.raises(ValueError, match="/dev/null"):
        tethersim.sweep(str(camp), "/dev/null")


def long_campaign(tmp_path, samples=400):
    camp = tmp_path / "long.toml"
    camp.write_text(f'[campaign]\ncase = "{CLOSED}"\nsamples = {samples}\nmodels = ["single_spring"]\n'
                    'set = ["simulation.t_end=3"]\n[[dispersion]]\nkey = "target.mass"\n'
                    'distribution = "uniform"\nmin = 90.0\nmax = 110.0\n')
    return camp


def test_keyboard_interrupt_stops_a_sweep_and_leaves_a_resumable_checkpoint(tmp_path):
    camp, out = long_campaign(tmp_path, samples=2000), tmp_path / "long.h5"
    timer = threading.Timer(0.5, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    t0 = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        tethersim.sweep(camp, out, threads=2)
    stopped = time.monotonic() - t0
    timer.join()
    # The signal is seen within 50 ms and ends the runs under way (about 3 ms
    # each here); the 2000 samples take about 3 s on 2 threads, six times the
    # timer's 0.5 s (400 once took longer than the timer, and no longer do).
    assert stopped < 5.0
    assert not out.exists()
    partial = tmp_path / "long.h5.partial"
    assert partial.exists()
    # A sweep without resume would discard it: refused.
    with pytest.raises(ValueError, match="--force"):
        tethersim.sweep(camp, out, threads=2)
    s = tethersim.sweep(camp, out, threads=2, resume=True)
    assert s["samples"] == 2000 and 0 < s["samples_run_now"] < 2000
    assert not partial.exists()


def test_sweep_and_case_arguments_are_checked_not_replaced(tmp_path):
    import pathlib
    camp = long_campaign(tmp_path, samples=2)
    for bad in ({"threads": 0}, {"threads": -1}, {"threads": 5000}, {"samples": 0}, {"samples": -3}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            tethersim.sweep(camp, tmp_path / "x.h5", **bad)
    with pytest.raises(TypeError, match="threads"):
        tethersim.sweep(camp, tmp_path / "x.h5", threads=1.5)
    with pytest.raises(ValueError, match="NUL"):
        tethersim.sweep(str(camp) + "\0.toml", tmp_path / "x.h5")
    with pytest.raises(ValueError, match="NUL"):
        tethersim.read_case(CLOSED + "\0junk")
    # pathlib.Path and numpy scalars are what callers pass.
    c = tethersim.read_case(pathlib.Path(CLOSED), {"tether.segments": np.int64(4), "target.mass": np.float32(90.0)})
    assert c["tether.segments"] == 4
    c["tether.segments"] = np.int32(6)
    assert c["tether.segments"] == 6
    with pytest.raises(ValueError, match="tether.segments.*64 bits"):
        c["tether.segments"] = 2 ** 70
    s = tethersim.sweep(pathlib.Path(camp), pathlib.Path(tmp_path / "p.h5"), threads=np.int64(1), samples=np.int64(2))
    assert s["samples"] == 2


def test_a_rigid_target_gives_its_attitude_and_rates_and_a_point_mass_none():
    tumbling = os.path.join(SRC, "cases", "capture_tumbling.toml")
    r = tethersim.run(tethersim.read_case(tumbling, {"simulation.t_end": 2.0}))
    q = r["series"]["target/attitude"]
    assert q.shape == (len(r["series"]["time"]), 4)
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)  # stored normalised
    assert r["units"]["target/angular_velocity"] == "rad/s"
    assert r["metrics"]["max_target_angular_rate_radps"] == pytest.approx(np.radians(5.0), rel=1e-6)
    point = tethersim.run(tethersim.read_case(CLOSED, {"simulation.t_end": 2.0}))
    assert "target/attitude" not in point["series"]
    assert point["metrics"]["max_target_angular_rate_radps"] is None
    with pytest.raises(ValueError, match="target.attachment.*point-mass target has no attitude"):
        tethersim.read_case(CLOSED, {"target.attachment": [1.0, 0.0, 0.0]})


def test_a_rigid_platform_gives_its_attitude_and_its_drum_axis_reads_back():
    rigid = os.path.join(SRC, "cases", "capture_rigid_platform.toml")
    c = tethersim.read_case(rigid, {"simulation.t_end": 2.0})
    assert c["drum.axis"] == [0.0, 0.0, 1.0]
    r = tethersim.run(c)
    q = r["series"]["platform/attitude"]
    assert q.shape == (len(r["series"]["time"]), 4)
    # The exit point 0.3 m to the side: the capture's pull turns the platform.
    assert r["metrics"]["max_platform_angular_rate_radps"] > 0.0
    axes = r["series"]["platform/body_axes"]
    assert np.allclose(np.einsum("tij,tkj->tik", axes, axes), np.eye(3), atol=1e-12)  # rows orthonormal
    with pytest.raises(ValueError, match="drum.axis"):
        tethersim.read_case(CLOSED, {"drum.axis": [0.0, 1.0, 0.0]})
