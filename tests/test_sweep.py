"""Sweeps: the grid and its seeds, the same bits serially, on a process pool and on a dask cluster,
nothing lost when a worker dies, every point recorded, the records as a data frame and heat maps."""

import json
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import ilc_control as ilc
from sweep_factories import always_dies, dies_once, fails_at

SMALL = dict(tau=[2, 4], radius=[0.1, 0.3], realisations=4, trials=6, seed=3)


def _numbers(result):
    # every field but the time taken
    return [{k: v for k, v in r.items() if k != "seconds"} for r in result.records]


@pytest.fixture(scope="module")
def serial():
    return ilc.Sweep(ilc.cases.injection_molding, **SMALL).run(workers=1, progress=False)


def test_grid_order_and_seeds():
    sweep = ilc.Sweep(ilc.cases.injection_molding, tau=[0, 4, 10], radius=[0.1, 0.5], laws=("indirect", "direct"),
                      seed=7)
    assert len(sweep) == 12
    assert [p.params for p in sweep.points[:3]] == [
        {"tau": 0, "radius": 0.1, "law": "indirect", "disturbance": "repetitive"},
        {"tau": 0, "radius": 0.1, "law": "direct", "disturbance": "repetitive"},
        {"tau": 0, "radius": 0.5, "law": "indirect", "disturbance": "repetitive"}]
    children = np.random.SeedSequence(7).spawn(12)
    for p, c in zip(sweep.points, children):
        assert p.seed.spawn_key == c.spawn_key and p.seed.entropy == 7
        assert np.array_equal(p.seed.generate_state(4), c.generate_state(4))


def test_bad_sweeps_are_clear_errors():
    f = ilc.cases.injection_molding
    with pytest.raises(TypeError, match="taus: not parameters of injection_molding .*tau, alpha"):
        ilc.Sweep(f, taus=[1])
    with pytest.raises(ValueError, match="laws: expected one of 'indirect', 'direct', got 'pd'"):
        ilc.Sweep(f, laws="pd")
    with pytest.raises(ValueError, match=r"radius: expected positive values, got \[0.0\]"):
        ilc.Sweep(f, radius=0)
    with pytest.raises(ValueError, match="tau: a value is given twice"):
        ilc.Sweep(f, tau=[4, 4])
    with pytest.raises(TypeError, match="tau: expected numbers or strings to sweep over, got list"):
        ilc.Sweep(f, tau=[[4]])
    with pytest.raises(TypeError, match="tau: expected numbers .*default is 4.*got '4'"):
        ilc.Sweep(f, tau=["4"])        # else every point would be recorded as an error
    with pytest.raises(TypeError, match="seed: expected an integer"):
        ilc.Sweep(f, seed=np.random.default_rng(0))
    with pytest.raises(TypeError, match="factory: expected a callable"):
        ilc.Sweep("injection_molding")
    with pytest.raises(ValueError, match="uncertainty: expected one of 'none', 'repeated', 'fresh'"):
        ilc.Sweep(f, uncertainty="fixed")
    with pytest.raises(ValueError, match="workers: only without a client"):
        ilc.Sweep(f).run(client=object(), workers=2)
    with pytest.raises(ValueError, match=r"store: expected a path ending in \.jsonl"):
        ilc.Sweep(f, tau=[0]).run(store="sweep.parquet", progress=False)


def test_a_record_is_the_chain_run_by_hand(serial):
    # point 3: tau = 4, radius 0.3, the indirect law; designed, certified and simulated with the i-th seed
    rec = serial.records[3]
    assert (rec["tau"], rec["radius"], rec["law"], rec["status"]) == (4, 0.3, "indirect", "designed")
    proc = ilc.cases.injection_molding(tau=4)           # its radius is 0.5: the point's is 0.3
    import dataclasses
    proc = dataclasses.replace(proc, uncertainty=dataclasses.replace(proc.uncertainty, radius=0.3))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        law = ilc.design_indirect_ilc(proc, ilc.design_inner_loop(proc, radius=0.3), disturbance="repetitive",
                                      radius=0.3)
        cert = ilc.certify(proc, law, radius=0.3)
        seed = np.random.SeedSequence(3).spawn(4)[3]
        res = ilc.ILCLoop(proc, law).run(6, uncertainty="repeated", disturbance="repetitive", realisations=4,
                                         seed=np.random.default_rng(seed))
    assert rec["certified"] == cert.certified and rec["worst_rho"] == cert.worst_rho
    assert rec["rms_final_mean"] == res.rms.mean(axis=0)[-1] and rec["rms_final_max"] == res.rms[:, -1].max()
    assert rec["rms_first"] == res.rms.mean(axis=0)[0]
    mean = res.rms.mean(axis=0)
    below = np.flatnonzero(mean >= 3.0)          # 1 % of the reference level 300, sustained
    assert rec["trials_to_1pct"] == (None if below.size and below[-1] == 5 else (below[-1] + 1 if below.size else 0))
    assert rec["stabilisability_radius"] == ilc.stabilisability_radius(proc, tol=1e-2)
    assert rec["seed"] == [3, 3]


def test_the_same_bits_serially_on_a_process_pool_and_on_dask(serial):
    from distributed import Client, LocalCluster

    sweep = ilc.Sweep(ilc.cases.injection_molding, **SMALL)
    pool = sweep.run(workers=2, progress=False)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        dask = sweep.run(client=client, progress=False)
    assert _numbers(pool) == _numbers(serial)
    assert _numbers(dask) == _numbers(serial)
    assert all(r["status"] == "designed" for r in serial.records)


def test_a_killed_worker_loses_nothing_and_a_rerun_computes_only_the_rest(tmp_path, serial):
    marker, store = tmp_path / "died", tmp_path / "sweep.jsonl"
    args = dict(SMALL, marker=str(marker))
    sweep = ilc.Sweep(dies_once, **args)
    # the pool is started again for the points not finished: the sweep completes, nothing lost
    with pytest.warns(RuntimeWarning, match="a worker process died"):
        first = sweep.run(workers=2, store=store, progress=False)
    assert marker.exists() and first.complete
    assert [{k: v for k, v in r.items() if k != "marker"} for r in _numbers(first)] == _numbers(serial)
    # a torn line, as an interruption while writing leaves, is dropped and its point computed again
    lines = store.read_text().splitlines()
    store.write_text("\n".join(lines[:-1]) + "\n" + lines[-1][:25])
    again = sweep.run(workers=2, store=store, progress=False)
    assert again.complete
    # every point is the uninterrupted serial run's (the factory's extra argument aside)
    clean = [{k: v for k, v in r.items() if k != "marker"} for r in _numbers(again)]
    assert clean == _numbers(serial)
    # and a third run computes nothing: every record is read back from the store
    before = store.read_text()
    third = sweep.run(workers=2, store=store, progress=False)
    assert store.read_text() == before and _numbers(third) == _numbers(again)
    with pytest.raises(ValueError, match="holds another sweep"):
        ilc.Sweep(dies_once, **dict(args, seed=4)).run(store=store, progress=False)


def test_a_worker_that_always_dies_stops_the_sweep_with_what_it_has(tmp_path, monkeypatch):
    from ilc_control.sweep import run as sweep_run
    monkeypatch.setattr(sweep_run, "POOL_RESTARTS", 1)      # one restart shows it (each costs a pool's start)
    store = tmp_path / "sweep.jsonl"
    sweep = ilc.Sweep(always_dies, tau=[0, 4], radius=[0.2], realisations=2, trials=3)
    with pytest.warns(RuntimeWarning, match="a worker process died"):
        with pytest.raises(RuntimeError, match=r"died 2 times.*not computed: \[(0, )?1\]") as exc:
            sweep.run(workers=2, store=store, progress=False)
    kept = [json.loads(line)["index"] for line in store.read_text().splitlines()[1:]]
    # the point that could be computed is stored once, unless the dying worker took it down every time
    # (a point in flight when a worker dies dies with it); it is then among those the error lists
    assert kept == [0] or (kept == [] and "[0, 1]" in str(exc.value))


def test_pool_workers_exit_with_a_killed_driver(tmp_path):
    import os
    import signal
    import time

    script = tmp_path / "driver.py"
    script.write_text(
        "import sys\nsys.path.insert(0, %r)\nimport ilc_control as ilc\nfrom sweep_factories import sleeps\n"
        "if __name__ == '__main__':\n"
        "    ilc.Sweep(sleeps, tau=[0, 4], radius=[0.2], folder=%r, realisations=2, trials=3)"
        ".run(workers=2, progress=False)\n" % (str(Path(__file__).parent), str(tmp_path)))
    driver = subprocess.Popen([sys.executable, str(script)])
    try:
        deadline = time.monotonic() + 120
        while len(list(tmp_path.glob("*.pid"))) < 2 and time.monotonic() < deadline:
            time.sleep(0.2)
        pids = [int(p.read_text()) for p in tmp_path.glob("*.pid")]
        assert len(pids) == 2
    finally:
        driver.send_signal(signal.SIGKILL)
        driver.wait()

    def alive(pid):
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        return True

    deadline = time.monotonic() + 30
    while any(alive(pid) for pid in pids) and time.monotonic() < deadline:
        time.sleep(0.2)
    left = [pid for pid in pids if alive(pid)]
    for pid in left:
        os.kill(pid, signal.SIGKILL)
    assert not left, f"workers {left} outlived their killed driver"


def test_a_point_that_raises_is_recorded_and_an_infeasible_one_says_why():
    res = ilc.Sweep(fails_at, tau=[0, 2], radius=[0.2, 9.0], realisations=2, trials=3).run(workers=1, progress=False)
    status = {(r["tau"], r["radius"]): (r["status"], r["message"]) for r in res.records}
    assert status[(2, 0.2)] == ("error", "RuntimeError: no process for tau = 2")
    assert status[(0, 0.2)][0] == "designed"
    # radius 9 is beyond the full-information bound at tau = 0 (7.75): no causal law exists
    st, msg = status[(0, 9.0)]
    assert st == "infeasible" and msg, msg
    assert res.records[0]["stabilisability_radius"] < 9.0


def test_records_as_a_data_frame_and_heat_maps(serial):
    df = serial.to_dataframe()
    assert list(df.index) == [0, 1, 2, 3] and {"tau", "radius", "certified", "rms_final_mean"} <= set(df.columns)
    assert df.loc[3, "rms_final_mean"] == serial.records[3]["rms_final_mean"]
    import matplotlib
    matplotlib.use("Agg")
    cplt = serial.plot("certified", "rms_final_mean")
    assert cplt.axes.shape == (2, 1)          # one row per measure, one column per law
    assert len([a for a in cplt.figure.axes if a.get_label() != "<colorbar>"]) == 2
    # the cells at the swept values, not an axis from tau = -2; certified said in two colours with a key
    top = cplt.axes[0, 0]
    assert list(top.get_xticks()) == [2, 4] and list(top.get_yticks()) == [0.1, 0.3]
    key = [a for a in cplt.figure.axes if a.get_label() == "<colorbar>"][0]
    assert [t.get_text() for t in key.get_yticklabels()] == ["not certified", "certified"]
    assert top.collections[0].get_cmap().N == 2
    with pytest.raises(ValueError, match="speed: not a swept parameter"):
        serial.plot("certified", x="speed")


def test_cli_sweep_writes_records_and_maps_and_resumes(tmp_path):
    cmd = [sys.executable, "-m", "ilc_control", "sweep", "--tau", "0:4:4", "--radius", "0.1:0.3:2",
           "--laws", "indirect", "--realisations", "2", "--trials", "4", "--workers", "1", "--out", str(tmp_path),
           "--no-progress"]
    first = subprocess.run(cmd, capture_output=True, text=True)
    assert first.returncode == 0, first.stderr
    assert "4 of 4 points: 4 designed" in first.stdout
    assert (tmp_path / "sweep.png").stat().st_size > 0
    records = (tmp_path / "sweep.jsonl").read_text()
    again = subprocess.run(cmd, capture_output=True, text=True)
    assert again.returncode == 0 and (tmp_path / "sweep.jsonl").read_text() == records
    bad = subprocess.run(cmd[:4] + ["--tau", "0:x"], capture_output=True, text=True)
    assert bad.returncode == 2 and "--tau: expected first:last[:step]" in bad.stderr


_SCRIPT = """
import warnings
import ilc_control as ilc
def my_process(tau=0):
    return ilc.cases.injection_molding(tau=tau)
sweep = ilc.Sweep({factory}, tau=[0, 4], radius=[0.3], realisations=2, trials=3, seed=0)
{body}
"""


def _script(tmp_path, factory, body, *, stdin=False):
    text = _SCRIPT.format(factory=factory, body=body)
    if stdin:
        return subprocess.run([sys.executable, "-"], input=text, capture_output=True, text=True, cwd=tmp_path,
                              timeout=600)
    path = tmp_path / "my_sweep.py"
    path.write_text(text)
    return subprocess.run([sys.executable, str(path)], capture_output=True, text=True, cwd=tmp_path, timeout=600)


def test_an_unguarded_script_gets_the_guard_not_a_broken_pool(tmp_path):
    # the README's example pasted into a script: spawned workers re-import it, and each would start the
    # sweep again ("An attempt has been made to start a new process ...", then BrokenProcessPool)
    out = _script(tmp_path, "ilc.cases.injection_molding", "res = sweep.run(workers=2, progress=False)")
    assert out.returncode != 0
    assert 'if __name__ == "__main__":' in out.stderr and "my_sweep.py (line 7)" in out.stderr
    assert "BrokenProcessPool" not in out.stderr and "bootstrapping" not in out.stderr
    guarded = _script(tmp_path, "ilc.cases.injection_molding",
                      'if __name__ == "__main__":\n    print(len(sweep.run(workers=2, progress=False).records))')
    assert guarded.returncode == 0 and guarded.stdout.strip() == "2", guarded.stderr


def test_a_factory_from_stdin_runs_serially_with_a_warning(tmp_path):
    body = ("with warnings.catch_warnings(record=True) as w:\n    warnings.simplefilter('always')\n"
            "    res = sweep.run(workers=2, progress=False)\n"
            "print(len(res.records), any('standard input' in str(x.message) for x in w))")
    out = _script(tmp_path, "my_process", body, stdin=True)
    assert out.returncode == 0 and out.stdout.split()[-2:] == ["2", "True"], out.stderr


def _store_lines(path):
    return path.read_text().splitlines()


@pytest.fixture(scope="module")
def stored(tmp_path_factory, serial):
    """A store of the SMALL sweep (4 points), made once; tests copy it and tamper with the copy."""
    path = tmp_path_factory.mktemp("store") / "small.jsonl"
    ilc.Sweep(ilc.cases.injection_molding, **SMALL).run(workers=1, progress=False, store=path)
    return path


def _rerun(path):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = ilc.Sweep(ilc.cases.injection_molding, **SMALL).run(workers=1, progress=False, store=path)
    return res, [str(w.message) for w in caught if "do not belong" in str(w.message)]


def test_a_store_serves_only_records_that_match_their_points(tmp_path, stored, serial):
    # found with a hand-edited store: a rewritten line, a fractional or negative index, a record of
    # another sweep, malformed lines; each was served (or crashed the reading) before
    lines = _store_lines(stored)
    header, recs = lines[0], [json.loads(x) for x in lines[1:]]
    other = dict(recs[1], seed=[99, 1])                    # the same parameters, another sweep's seed
    tampered = [header,
                json.dumps(dict(recs[0], tau=99, certified=True)),       # claims point 0 at another tau
                json.dumps(dict(recs[3], index=4.7)),
                json.dumps(dict(recs[2], index=-1)),
                json.dumps(other), '{"foo": 1}', "3", "",
                *[json.dumps(r) for r in recs[2:]]]
    path = tmp_path / "s.jsonl"
    path.write_text("\ufeff" + "\n".join(tampered) + "\n")     # a byte-order mark an editor added
    res, warned = _rerun(path)
    assert warned and "6 line(s)" in warned[0]
    assert [r["index"] for r in res.records] == list(range(4))
    for got, want in zip(res.records, serial.records):
        assert {k: got[k] for k in ("tau", "radius", "law", "seed", "status", "certified", "rms_final_mean")} == \
               {k: want[k] for k in ("tau", "radius", "law", "seed", "status", "certified", "rms_final_mean")}
    # the bad lines are gone from the file, the good ones kept; a second rerun warns of nothing
    assert len(_store_lines(path)) == 5
    assert _rerun(path)[1] == []


def test_a_torn_last_line_is_cut_atomically(tmp_path, stored, monkeypatch):
    path = tmp_path / "s.jsonl"
    text = stored.read_text()
    path.write_text(text + '{"index": 3, "ta')                # a kill in the middle of a write
    from ilc_control import _jsonl

    def failing_replace(src, dst):                             # the repair's last step fails
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(_jsonl.os, "replace", failing_replace)
    with pytest.raises(OSError, match="cannot write it"):
        _rerun(path)
    assert path.read_text() == text + '{"index": 3, "ta'      # nothing lost: the file is as it was
    monkeypatch.undo()
    res, _ = _rerun(path)
    assert path.read_text() == text and len(res.records) == 4


def test_a_store_of_the_first_kind_is_read_and_written_again_sealed(tmp_path, stored, serial):
    # as main wrote it before the checksums: kind 1, no "sum"; its points are served, not computed again
    lines = [json.loads(x) for x in _store_lines(stored)]
    old = [{k: v for k, v in o.items() if k != "sum"} for o in lines]
    old[0]["kind"] = "ilc-control/sweep/1"
    for rec in old[1:]:
        rec["seconds"] = 12345.0                             # a time no point computed now would take
    path = tmp_path / "s.jsonl"
    path.write_text("".join(json.dumps(o) + "\n" for o in old))
    res, warned = _rerun(path)
    assert warned == [] and [r["seconds"] for r in res.records] == [12345.0] * 4
    assert _numbers(res) == _numbers(serial)
    new = [json.loads(x) for x in _store_lines(path)]
    assert new[0]["kind"] == "ilc-control/sweep/2" and all("sum" in o for o in new)
    # and a certified flag or a final RMS edited in the sealed store is dropped and computed again
    new[1]["certified"], new[2]["rms_final_mean"] = False, 0.5 * new[2]["rms_final_mean"]
    path.write_text("".join(json.dumps(o) + "\n" for o in new))
    res, warned = _rerun(path)
    assert warned and "2 line(s)" in warned[0] and "checksum does not match" in warned[0]
    assert _numbers(res) == _numbers(serial) and [r["seconds"] for r in res.records].count(12345.0) == 2


def test_factories_are_told_apart_or_refused():
    import functools

    f = ilc.cases.injection_molding
    a = ilc.Sweep(functools.partial(f, alpha=60), tau=[0], radius=[0.3])
    b = ilc.Sweep(functools.partial(f, alpha=200), tau=[0], radius=[0.3])
    assert a.spec_hash() != b.spec_hash() and "alpha=60" in a.spec()["factory"]
    with pytest.raises(TypeError, match="lambda or a function defined inside another"):
        ilc.Sweep(lambda tau: f(tau=tau), tau=[0])

    def local(tau):
        return f(tau=tau)

    with pytest.raises(TypeError, match="define it at module level"):
        ilc.Sweep(local, tau=[0])


def test_bad_clients_and_radii_are_refused_before_anything_is_made(tmp_path):
    f = ilc.cases.injection_molding
    with pytest.raises(TypeError, match="client: expected a distributed.Client, got str"):
        ilc.Sweep(f, tau=[0]).run(client="nonsense", store=tmp_path / "s.jsonl", progress=False)
    assert not (tmp_path / "s.jsonl").exists()
    with pytest.raises(TypeError, match="radius: expected numbers"):
        ilc.Sweep(f, radius="0.5")


def test_an_unwritable_store_is_found_before_a_point_is_computed(tmp_path, stored):
    import os

    if os.geteuid() == 0:               # root writes anywhere: a read-only file system instead
        path = tmp_path / "s.jsonl"
        path.write_text(stored.read_text())
        real = open

        def readonly(p, mode="r", *a, **k):
            if str(p) == str(path) and "a" in mode:
                raise PermissionError(13, "Permission denied")
            return real(p, mode, *a, **k)

        import builtins
        builtins.open, saved = readonly, builtins.open
        try:
            with pytest.raises(OSError, match="store: cannot write"):
                ilc.Sweep(ilc.cases.injection_molding, **SMALL).run(workers=1, progress=False, store=path)
        finally:
            builtins.open = saved
    else:
        folder = tmp_path / "ro"
        folder.mkdir()
        (folder / "s.jsonl").write_text(stored.read_text())
        folder.chmod(0o500)
        (folder / "s.jsonl").chmod(0o400)
        with pytest.raises(OSError, match="store: cannot write"):
            ilc.Sweep(ilc.cases.injection_molding, **SMALL).run(workers=1, progress=False, store=folder / "s.jsonl")
