"""Project, check, engine, decide: the same answers as the command line, and
errors that say where."""

import json
import math
import subprocess

import pytest

import contextflow as cf


def test_the_embedded_defaults_and_the_shipped_project_check_clean(repo):
    assert cf.Project.load().check() == []
    project = cf.Project.load(repo)
    assert project.root == str(repo)
    assert project.check() == []


def test_check_returns_located_diagnostics(repo):
    bad = repo / "tests" / "fixtures" / "errors" / "rules_unreachable.yaml"
    diags = cf.Project.load(repo).check([bad])
    assert diags, "a rule file with an unreachable row must not check clean"
    first = diags[0]
    assert isinstance(first, cf.Diagnostic)
    assert first.file.endswith("rules_unreachable.yaml")
    assert (first.line, first.column) == (9, 9)
    assert first.severity in ("error", "warning") and first.code and first.message
    assert str(first).startswith(f"{first.severity}[{first.code}]")


def test_decide_gives_the_row_and_update_contextflow_decide_prints(repo, cli):
    wf_path = repo / "tests" / "fixtures" / "decide" / "sink_c3_active.cf"
    packet_path = repo / "contracts" / "examples" / "evidence" / "sink_search_in_view.json"
    out = subprocess.run(
        [cli, "decide", "--json", "--workflow", str(wf_path), "--evidence", str(packet_path)],
        cwd=repo, check=True, capture_output=True, text=True,
    )
    expected = json.loads(out.stdout)
    engine = cf.Project.load(repo).engine()
    wf = engine.workflow(wf_path)
    packet = json.loads(packet_path.read_text())
    d = engine.decide(wf, packet)
    assert d.row == expected["fired"]
    assert d.update == expected["update"]
    assert d.explanation == expected["explanation"]
    assert {f["name"]: f["value"] for f in expected["factors"]} == d.factors
    # JSON text and a packet read once decide the same.
    assert engine.decide(wf, packet_path.read_text()).row == d.row
    assert engine.decide(wf, engine.packet(packet)).update == d.update
    assert d.rules == engine.digest and len(engine.digest) == 16


def test_a_bad_packet_raises_a_located_error():
    engine = cf.Project.load().engine()
    wf = engine.instantiate("Walk out of the bedroom and stop at the sink.")
    with pytest.raises(cf.ContextFlowError) as e:
        engine.decide(wf, {"region": "kitchn"})
    err = e.value
    assert (err.line, err.column) == (1, 11)
    assert err.diagnostics[0].help == "did you mean `kitchen`?"
    assert "expected a class of the label ontology" in str(err)
    for bad, words in [
        ({"progress": "far"}, "must be a prob"),
        ({"region": float("nan")}, "not a number JSON can carry"),
        ({1: "x"}, "not a string"),
        ([1, 2], "a packet is a dict"),
        ({"region": object()}, "cannot be read as JSON"),
    ]:
        with pytest.raises(cf.ContextFlowError, match=words):
            engine.decide(wf, bad)


def test_contracts_with_an_error_say_where_in_the_text():
    engine = cf.Project.load().engine()
    text = 'workflow w {\n  stage A { goal: "x" carrier: nobody }\n}\n'
    with pytest.raises(cf.ContextFlowError) as e:
        engine.workflow_from_text(text, name="mine.cf")
    assert e.value.file == "mine.cf" and e.value.line == 2
    assert e.value.rendered.startswith("error[")
    assert e.value.diagnostics[0].column >= 1


def test_a_project_reads_workflows_against_its_own_schema(repo):
    project = cf.Project.load(repo)
    wf = project.workflow(repo / "contracts" / "examples" / "sink_trace.cf")
    assert [s["id"] for s in wf.stages] == ["C1", "C2", "C3", "C4"]
    engine = project.engine()
    assert engine.decide(wf, {"region": "closet"}).row
    assert len(project.instantiate("Walk out of the bedroom and stop at the sink.")) == 2
    assert engine.warnings == []


def test_a_missing_file_is_an_error_not_a_crash(tmp_path):
    engine = cf.Project.load().engine()
    with pytest.raises(cf.ContextFlowError, match="cannot read"):
        engine.workflow(tmp_path / "nope.cf")
    with pytest.raises(cf.ContextFlowError):
        cf.Project.load(tmp_path).engine()


def test_factors_and_context_are_typed():
    engine = cf.Project.load().engine()
    wf = engine.instantiate("Walk out of the bedroom and stop at the sink.")
    d = engine.decide(wf, {"region": "hallway", "progress": 0.9}, explain=False)
    assert d.explanation is None
    assert set(d.factors) and all(v is None or isinstance(v, (bool, int, float, str)) for v in d.factors.values())
    assert isinstance(d.context["active.handoff"], bool)
    assert d.kind in {"continue", "refine", "transfer", "promote", "repair", "complete"}
    assert not any(isinstance(v, float) and math.isnan(v) for v in d.factors.values())


def test_a_dict_reads_as_its_json_text_does(repo):
    engine = cf.Project.load(repo).engine()
    wf = engine.workflow(repo / "tests" / "fixtures" / "decide" / "sink_c3_active.cf")
    packet = json.loads((repo / "contracts" / "examples" / "evidence" / "sink_search_in_view.json").read_text())
    for observation in ['a "quoted" basin\\ on the\nright\t', "évier à droite ✓", "\x01\x1f"]:
        for progress in (1, 1.0, 0.1 + 0.2, 1e-7, 0):
            p = dict(packet, observation=observation, progress=progress)
            a, b = engine.decide(wf, p), engine.decide(wf, json.dumps(p))
            assert (a.row, a.update, a.factors) == (b.row, b.update, b.factors), p
