"""Sessions stepped from Python: the same decisions as `follow`, Python
executors driven through the port, traces that replay, and rules reloaded
while a session runs."""

import importlib.util
import subprocess
import time

import pytest

import contextflow as cf
from conftest import FIXTURES, fixture_sequence, follow


@pytest.mark.parametrize("name", FIXTURES)
def test_a_packets_session_decides_as_follow_does(repo, cli, name):
    engine = cf.Project.load(repo).engine()
    wf_path, packets = fixture_sequence(name)
    got = []
    with cf.Session(engine, engine.workflow(wf_path), mode="packets") as s:
        for step, packet in packets:
            o = s.decide(step, packet)
            if o.decided:
                got.append((step, o.row, o.update))
    assert got == follow(cli, name)


def load_example(repo):
    spec = importlib.util.spec_from_file_location("python_executor", repo / "examples" / "python_executor.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_example_drives_python_executors_to_the_sink(repo, capsys):
    example = load_example(repo)
    assert example.main() == 0
    out = capsys.readouterr().out
    assert "complete_at_endpoint" in out and "stopped at" in out
    assert "in the bathroom" in out


class Recording(cf.Executor):
    """An executor that records what the engine asked of it."""

    def __init__(self):
        self.calls = []

    def start(self, executor, goal):
        self.calls.append(("start", executor, goal["stage"]))

    def stop(self):
        self.calls.append(("stop",))

    def restart(self):
        self.calls.append(("restart",))

    def report(self):
        return {"status": "running", "progress": 0.5, "confidence": 0.8}


def test_port_calls_reach_the_python_executor_in_order():
    engine = cf.Project.load().engine()
    wf = engine.instantiate("Walk out of the bedroom and stop at the sink in the bathroom.")
    ex = Recording()
    s = cf.Session(engine, wf, ex, latency=0)
    assert ex.calls == [("start", "route_nav", "S1")]
    seen = []
    for step in range(6):
        o = s.step(step, {"region": "hallway" if step > 1 else "bedroom"})
        seen.extend(o.port)
    handed = [c for c in ex.calls[1:] if c[0] == "start"]
    assert [(c["executor"], c["stage"]) for c in seen if c["call"] in ("start", "reassign")] == [c[1:] for c in handed]
    assert s.workflow.active == "S2", s.workflow.stages
    s.close()
    with pytest.raises(cf.ContextFlowError, match="closed"):
        s.step(7, {})


def test_an_executor_that_raises_surfaces_its_error():
    class Broken(Recording):
        def start(self, executor, goal):
            raise RuntimeError("the arm is unplugged")

    engine = cf.Project.load().engine()
    wf = engine.instantiate("Walk out of the bedroom and stop at the sink.")
    with pytest.raises(RuntimeError, match="unplugged"):
        cf.Session(engine, wf, Broken())


def test_bad_observations_and_reports_are_located_errors():
    engine = cf.Project.load().engine()
    wf = engine.instantiate("Walk out of the bedroom and stop at the sink.")
    s = cf.Session(engine, wf)
    with pytest.raises(cf.ContextFlowError, match="did you mean `sink`"):
        s.step(0, {"detections": [{"label": "snik", "distance": 1, "confidence": 0.9}]})
    with pytest.raises(cf.ContextFlowError, match="unknown key `regoin`"):
        s.step(0, {"regoin": "bedroom"})
    with pytest.raises(cf.ContextFlowError, match="unknown executor status"):
        s.step(0, {}, report={"status": "done"})
    with pytest.raises(cf.ContextFlowError, match="takes `step"):
        s.decide(0, {})


def test_a_trace_written_from_python_replays_unchanged(repo, cli, tmp_path):
    engine = cf.Project.load(repo).engine()
    wf_path, packets = fixture_sequence("normal_progress.json")
    trace = tmp_path / "t.jsonl"
    with cf.Session(engine, engine.workflow(wf_path), mode="packets", trace=trace) as s:
        for step, packet in packets:
            s.decide(step, packet)
    report = cf.replay(engine, trace)
    assert report["records"] > 0 and report["changed"] == 0
    assert len(report["segments"]) == 1 and report["segments"][0]["replayed_with"]
    assert subprocess.run([cli, "replay", str(trace)], cwd=repo).returncode == 0


def run_until_first_handoff(session, packets):
    rest = iter(packets)
    for step, packet in rest:
        if session.decide(step, packet).row == "handoff":
            break
    return rest


def test_reload_swaps_an_edited_row_in_between_decisions_and_keeps_it_through_a_broken_edit(project_copy, cli, tmp_path):
    rules = project_copy / "rules" / "default.yaml"
    original = rules.read_text()
    engine = cf.Project.load(project_copy).engine()
    before = engine.digest
    wf_path, packets = fixture_sequence("normal_progress.json")
    trace = tmp_path / "reload.jsonl"
    s = cf.Session(engine, engine.workflow(wf_path), mode="packets", trace=trace)
    rest = run_until_first_handoff(s, packets)
    assert engine.reload() is False  # nothing changed yet
    rules.write_text(original.replace("  - id: handoff\n", "  - id: handoff_edited\n"))
    assert engine.reload() is True and engine.digest != before
    rules.write_text(original.replace("hit_policy: first", "hit_policy: [first"))
    with pytest.raises(cf.ContextFlowError) as e:
        engine.reload()
    assert e.value.file.endswith("default.yaml") and e.value.line is not None
    rows = [s.decide(step, packet).row for step, packet in rest]
    assert "handoff_edited" in rows and "handoff" not in rows
    assert s.close() == len(follow(cli, "normal_progress.json"))
    rules.write_text(original.replace("  - id: handoff\n", "  - id: handoff_edited\n"))
    report = cf.replay(cf.Project.load(project_copy).engine(), trace)
    assert [seg["digest"] for seg in report["segments"]][0] == before
    assert len(report["segments"]) == 2 and report["changed"] == 1


def test_watch_reloads_on_its_own_thread(project_copy):
    rules = project_copy / "rules" / "default.yaml"
    original = rules.read_text()
    engine = cf.Project.load(project_copy).engine()
    before = engine.digest
    engine.watch(interval=0.02)
    try:
        rules.write_text(original.replace("  - id: handoff\n", "  - id: handoff_watched\n"))
        events = []
        deadline = time.monotonic() + 20
        while not any(e["outcome"] == "swapped" for e in events) and time.monotonic() < deadline:
            time.sleep(0.02)
            events += engine.reloads()
        # The watcher waits for a save to settle: the half-written file is
        # never reloaded.
        assert [e["outcome"] for e in events] == ["swapped"], events
        assert engine.digest == events[0]["rules"] != before
        assert "handoff_watched" in engine.rows
    finally:
        engine.unwatch()


def test_watch_needs_files_on_disk():
    with pytest.raises(cf.ContextFlowError, match="nothing to watch"):
        cf.Project.load().engine().watch()
