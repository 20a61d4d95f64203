"""The Python package against the `ikt` command: same numbers, same files,
errors that name the key, Ctrl-C that keeps what was measured."""

import faulthandler
import json
import os
import pydoc
import signal
import subprocess
import threading
from pathlib import Path

import pytest

import ikt

ROOT = Path(__file__).resolve().parents[2]
IKT = os.environ.get("IKT", str(ROOT / "target" / "release" / "ikt"))
SMOKE = ROOT / "scenarios" / "smoke.toml"
GROUPS = ROOT / "scenarios" / "groups.toml"


def cli(*args: str) -> None:
    subprocess.run([IKT, *args], check=True, timeout=300, stdout=subprocess.DEVNULL)


def files(d: Path):
    return {f: (d / f).read_bytes() for f in ["timeseries.csv", "trees.json", "scenario.toml"]}


@pytest.mark.parametrize("layout", [["--layout", "processes"], ["--layout", "tasks", "--transport", "mem"]])
def test_a_run_equals_ikt_run_bit_for_bit(tmp_path, layout):
    sets = {"ticks": 2500, "modality": "EBU", "comm_range": 250.0}
    r = ikt.run(SMOKE, seed=5, set=sets, out=tmp_path / "py", progress=False)
    cli("run", str(SMOKE), "--seed", "5", "--set", "ticks=2500", "--set", "modality=EBU", "--set",
        "comm_range=250.0", "--quiet", "--out", str(tmp_path / "cli"), *layout)
    theirs = json.loads((tmp_path / "cli" / "summary.json").read_text())
    assert ikt.comparable(r.summary) == ikt.comparable(theirs)
    assert r.summary["queries"] > 0 and r.summary["ticks_run"] == 2500
    assert files(tmp_path / "py") == files(tmp_path / "cli")
    # What came back is what was written.
    assert json.loads((tmp_path / "py" / "summary.json").read_text()) == r.summary
    assert (tmp_path / "py" / "timeseries.csv").read_text() == r.timeseries.to_csv(index=False)
    assert {int(k): v for k, v in json.loads((tmp_path / "py" / "trees.json").read_text()).items()} == r.trees


def test_the_time_series_is_a_dataframe_with_a_column_per_group():
    r = ikt.run(GROUPS, set={"ticks": 1500}, progress=False)
    df = r.timeseries
    assert list(df["tick"][:3]) == [0, 100, 200] and df["tick"].iloc[-1] == 1500
    groups = [g["name"] for g in r.summary["groups"]]
    assert groups == ["ignorant", "scouts", "blue-green", "sorter"]
    for g in r.summary["groups"]:
        levels = [f"{g['name']}/level{k}" for k in range(5)]
        assert (df[levels].sum(axis=1) == g["count"]).all(), g["name"]
        assert list(df[levels].iloc[-1]) == g["knowledge_levels"]
    assert r.summary["groups"][1]["known_at_start"] == ["red", "yellow"]


def test_set_is_the_command_lines_set(tmp_path):
    r = ikt.run(SMOKE, set={"ticks": 800, "modality": "QRA", "robots.ignorant": 5}, progress=False)
    cli("run", str(SMOKE), "--set", "ticks=800", "--set", "modality=QRA", "--set", "robots.ignorant=5",
        "--layout", "tasks", "--transport", "mem", "--quiet", "--out", str(tmp_path))
    theirs = json.loads((tmp_path / "summary.json").read_text())
    assert r.summary["robots"] == 6 and r.summary["modality"] == "QRA"
    assert ikt.comparable(r.summary) == ikt.comparable(theirs)
    assert ikt.scenario(SMOKE, set={"robots.ignorant": 5})["robots"]["ignorant"] == 5


def test_a_bad_scenario_raises_naming_the_key(tmp_path):
    with pytest.raises(ikt.ScenarioError) as e:
        ikt.run(SMOKE, set={"comm_range": -1}, progress=False)
    assert e.value.key == "comm_range" and "positive" in e.value.reason
    with pytest.raises(ikt.ScenarioError) as e:
        ikt.scenario(SMOKE, set={"robots.purple": 3})
    assert e.value.key == "robots.purple"
    tree = tmp_path / "t.xml"
    tree.write_text('<root BTCPP_format="4">\n  <BehaviorTree ID="t">\n    <Sequence><target_seen/><fly/></Sequence>\n'
                    '  </BehaviorTree>\n</root>\n')
    sc = tmp_path / "s.toml"
    sc.write_text('[[robots.group]]\nname = "g"\ncount = 2\ntree = "t.xml"\n')
    with pytest.raises(ikt.ScenarioError) as e:
        ikt.run(sc, progress=False)
    assert e.value.key == "robots.group[0].tree"
    assert "t.xml: line 3" in e.value.reason and "fly" in e.value.reason
    with pytest.raises(ikt.ScenarioError) as e:
        ikt.run(tmp_path / "missing.toml", progress=False)
    assert e.value.key == ""


def test_a_sweep_writes_what_ikt_sweep_writes_and_resumes(tmp_path):
    study = tmp_path / "range.toml"
    study.write_text(f'''name = "range"
scenario = "{SMOKE}"
trials = 2
first_seed = 1
[set]
ticks = 1500
stop_when_collected = false
[grid]
comm_range = [150.0, 400.0]
[[plot]]
kind = "lines"
file = "queries.png"
x = "comm_range"
y = ["queries"]
''')
    s = ikt.sweep(study, out=tmp_path / "out", progress=False)
    assert s.failed == 0 and s.dir == tmp_path / "out" and s.name == "range"
    assert list(s.aggregate["comm_range"]) == [150, 400] and list(s.aggregate["trials"]) == [2, 2]
    assert len(s.trials) == 4 and set(s.trials["seed"]) == {1, 2}
    assert (s.dir / "report.md").read_text() == s.report and "range" in s.report
    assert (s.dir / "queries.png").stat().st_size > 1000
    one = s.dir / "trials" / "comm_range-400.0" / "seed-2" / "summary.json"
    r = ikt.run(SMOKE, seed=2, set={"ticks": 1500, "stop_when_collected": False, "comm_range": 400.0}, progress=False)
    assert ikt.comparable(json.loads(one.read_text())) == ikt.comparable(r.summary)
    again = ikt.sweep([study], out=tmp_path / "out", progress=False)
    assert again[0].aggregate.equals(s.aggregate)


def test_a_sweep_through_a_dask_cluster_equals_ikt_sweep(tmp_path):
    from dask.distributed import Client, LocalCluster

    study = tmp_path / "range.toml"
    study.write_text(f'''name = "range"
scenario = "{SMOKE}"
trials = 3
first_seed = 7
[set]
ticks = 1200
stop_when_collected = false
[grid]
comm_range = [150.0, 400.0]
''')
    cli("sweep", str(study), "--out", str(tmp_path / "cli"), "--quiet")
    # Two worker processes on loopback, no dashboard: nothing listens beyond this machine.
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster, Client(cluster) as client:
        s = ikt.sweep(study, out=tmp_path / "dask", executor=client, shards=4, progress=False)
    assert s.failed == 0 and len(s.trials) == 6
    for f in ["trials.csv", "aggregate.csv"]:
        assert (tmp_path / "dask" / f).read_bytes() == (tmp_path / "cli" / f).read_bytes(), f
    mine, theirs = (tmp_path / "dask" / "report.md").read_text(), (tmp_path / "cli" / "report.md").read_text()
    # The header counts trials run now and reused; the claims and numbers are the same.
    assert mine.split("Method:", 1)[1] == theirs.split("Method:", 1)[1]
    with pytest.raises(ValueError, match="out="):
        ikt.sweep(study, executor=client)


def test_ctrl_c_keeps_what_was_measured(tmp_path):
    timer = threading.Timer(1.0, lambda: signal.raise_signal(signal.SIGINT))
    timer.start()
    # Bounded: if Ctrl-C did not stop the run, its 50 million ticks would
    # never end; after 120 s the process prints every thread's stack and exits.
    faulthandler.dump_traceback_later(120, exit=True)
    try:
        with pytest.raises(ikt.Interrupted) as e:
            ikt.run(SMOKE, set={"ticks": 50_000_000, "stop_when_collected": False}, out=tmp_path, progress=False)
    finally:
        faulthandler.cancel_dump_traceback_later()
    timer.cancel()
    s = e.value.run.summary
    assert s["complete"] is False and 0 < s["ticks_run"] < 50_000_000
    assert json.loads((tmp_path / "summary.json").read_text())["ticks_run"] == s["ticks_run"]
    assert isinstance(e.value, KeyboardInterrupt)
    # The next run runs: the interrupt is not left behind.
    assert ikt.run(SMOKE, set={"ticks": 300}, progress=False).summary["complete"] is True


def test_a_stopped_run_resumes_from_its_checkpoint_with_the_undisturbed_numbers(tmp_path):
    sets = {"ticks": 200_000, "stop_when_collected": False, "checkpoint.every": 500}
    timer = threading.Timer(1.0, lambda: signal.raise_signal(signal.SIGINT))
    timer.start()
    faulthandler.dump_traceback_later(120, exit=True)
    try:
        with pytest.raises(ikt.Interrupted) as e:
            ikt.run(SMOKE, set=sets, out=tmp_path / "stopped", progress=False)
    finally:
        faulthandler.cancel_dump_traceback_later()
    timer.cancel()
    stopped_at = e.value.run.summary["ticks_run"]
    assert 0 < stopped_at < 200_000 and (tmp_path / "stopped" / "checkpoint.bin").exists()
    r = ikt.run(resume=tmp_path / "stopped", progress=False)
    # The last checkpoint whose tick was complete when the run stopped.
    assert r.summary["recovered"]["resumed_from"] in (stopped_at // 500 * 500, stopped_at // 500 * 500 - 500)
    whole = ikt.run(SMOKE, set=sets, out=tmp_path / "whole", progress=False)
    assert ikt.comparable(r.summary) == ikt.comparable(whole.summary)
    assert files(tmp_path / "stopped") == files(tmp_path / "whole")
    with pytest.raises(ValueError):
        ikt.run(resume=tmp_path / "whole", set={"ticks": 5}, progress=False)


def test_help_says_what_each_function_does():
    text = pydoc.render_doc(ikt, renderer=pydoc.plaintext)
    for name in ["run(", "sweep(", "scenario(", "comparable(", "ScenarioError", "Interrupted", "DataFrame"]:
        assert name in text, name
    assert ikt.run.__annotations__["return"] in ("Run", ikt.Run)
