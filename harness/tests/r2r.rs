//! The agents on R2R's navigation graphs, through the same loop as in the
//! houses; the teacher-forced timing. Reads `../shared/data`.

use contextflow::project::Project;
use contextflow::runtime::replay::replay_stream;
use contextflow::runtime::BeliefConfig;
use contextflow_harness::agents::{Agent, Engines};
use contextflow_harness::align::{align, classify, teacher_forced, Timing, PEOPLE_ROW};
use contextflow_harness::bench::Traces;
use contextflow_harness::r2r::{aggregate, run, Course, R2rData, R2rOptions, R2rResult};
use contextflow_sim::graph::data::DataDir;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn data_dir() -> PathBuf {
    root().join("../shared/data")
}

fn setup(agents: &[Agent], limit: usize) -> (Engines, R2rData) {
    let project = Project::locate(Some(&root()));
    let engines = Engines::load(&project, None, agents).expect("engines");
    let data = R2rData::load(
        &data_dir(),
        "val_seen",
        Some(limit),
        &project.ontology().unwrap(),
    )
    .expect("val_seen reads");
    (engines, data)
}

fn opts(out: Option<PathBuf>) -> R2rOptions {
    R2rOptions {
        threads: 2,
        out,
        traces: Traces::ContextFlow,
        progress: false,
        repairs: Default::default(),
        belief: Default::default(),
        faults: None,
        first_move_given: false,
        claim_unseen_targets: false,
    }
}

/// The agents' runs on the first 12 val_seen instructions (the data, then
/// the runs with the default options, then with `changed`), in job order.
fn plain_and(agents: &[Agent], changed: R2rOptions) -> (R2rData, Vec<R2rResult>, Vec<R2rResult>) {
    let (engines, data) = setup(agents, 12);
    let plain = run(&data, agents, &engines, &opts(None)).unwrap();
    let other = run(&data, agents, &engines, &changed).unwrap();
    (data, plain, other)
}

/// The sensitivity check that has route navigation claim the targets it
/// never sighted: the reference agents walk as ever, and some of the
/// others' runs go otherwise (a claim where there was a failure).
#[test]
fn claimed_unseen_targets_change_the_executor_s_report_only() {
    let claim = R2rOptions {
        claim_unseen_targets: true,
        ..opts(None)
    };
    let (_, plain, claimed) = plain_and(&[Agent::ExecDriven, Agent::Random], claim);
    let mut otherwise = 0;
    for (c, p) in claimed.iter().zip(&plain) {
        assert_eq!((c.index, c.agent), (p.index, p.agent));
        if c.agent == Agent::Random {
            assert_eq!(c.path, p.path, "the random walk has no executor");
        } else {
            otherwise += usize::from(c.path != p.path);
        }
    }
    assert!(
        otherwise > 0,
        "some stages spend their moves on an unseen target"
    );
}

/// The diagnostic that gives the first move: the layer and the baselines
/// walk on from the reference's second viewpoint, the references as ever.
#[test]
fn a_given_first_move_is_the_reference_path_s_for_the_agents_only() {
    let given = R2rOptions {
        first_move_given: true,
        ..opts(None)
    };
    let agents = [Agent::ContextFlow, Agent::ExecDriven, Agent::Random];
    let (data, plain, results) = plain_and(&agents, given);
    let mut moved_otherwise = 0;
    for (r, p) in results.iter().zip(&plain) {
        let reference = &data.episodes[r.index].episode.path;
        if r.agent == Agent::Random {
            assert_eq!(r.path, p.path, "the random walk is not given a move");
            continue;
        }
        assert_eq!(r.path[..2], reference[..2], "{}", r.episode);
        moved_otherwise += usize::from(p.path.get(1) != reference.get(1));
    }
    assert!(moved_otherwise > 0, "some first moves are wrong without it");
}

#[test]
fn every_agent_runs_on_the_graph_and_the_references_bracket_them() {
    let agents = [
        Agent::ContextFlow,
        Agent::ExecDriven,
        Agent::FullReplan,
        Agent::NoPromote,
        Agent::Random,
        Agent::Oracle,
    ];
    let (engines, data) = setup(&agents, 24);
    let results = run(&data, &agents, &engines, &opts(None)).unwrap();
    assert_eq!(results.len(), 24 * agents.len());
    let report = aggregate(&data, results.clone());
    let row = |a: Agent| report.rows.iter().find(|r| r.agent == a).unwrap().summary;
    let oracle = row(Agent::Oracle);
    assert_eq!(oracle.sr, 1.0, "the shortest path always arrives");
    assert!((oracle.spl - 1.0).abs() < 1e-6);
    for a in agents {
        let s = row(a);
        assert!(
            s.sr <= oracle.sr && s.spl <= oracle.spl + 1e-9,
            "{}",
            a.name()
        );
        assert_eq!(s.episodes, 24);
        let courses = &report.rows.iter().find(|r| r.agent == a).unwrap().courses;
        let total: f64 = courses.values().sum();
        assert!(
            (total - 1.0).abs() < 1e-9,
            "{}: every run has one course",
            a.name()
        );
        assert!((courses[&Course::Succeeded] - s.sr).abs() < 1e-9);
    }
    let random = &report
        .rows
        .iter()
        .find(|r| r.agent == Agent::Random)
        .unwrap()
        .courses;
    assert!(
        random[&Course::LeftAtFirstMove] > 0.0,
        "a random first move leaves the reference path sometimes"
    );
    for r in &results {
        // Paths walk navigable edges from the episode's start.
        let e = &data.episodes[r.index];
        let b = &data.world(e).building;
        assert_eq!(r.path[0], e.episode.path[0]);
        for w in r.path.windows(2) {
            let (a, c) = (b.viewpoint(&w[0]).unwrap(), b.viewpoint(&w[1]).unwrap());
            assert!(
                b.viewpoints[a].neighbours.contains(&c),
                "{} walks a non-edge",
                r.episode
            );
        }
        assert!(r.metrics.steps <= 40, "the budget holds");
    }
    // Same inputs, same results, byte for byte.
    let again = run(&data, &agents, &engines, &opts(None)).unwrap();
    assert_eq!(
        serde_json::to_string(&results).unwrap(),
        serde_json::to_string(&again).unwrap()
    );
}

#[test]
fn a_graph_trace_replays_with_no_changed_decision() {
    let (engines, data) = setup(&[Agent::ContextFlow], 6);
    let out = std::env::temp_dir().join(format!("cf-r2r-trace-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let results = run(
        &data,
        &[Agent::ContextFlow],
        &engines,
        &opts(Some(out.clone())),
    )
    .unwrap();
    let engine = engines.get(Agent::ContextFlow);
    let mut records = 0;
    for r in &results {
        let rel = r.trace.as_ref().expect("the layer's runs are traced");
        let path = out.join(rel);
        let stream = contextflow::runtime::trace::open(&path).unwrap();
        let report = replay_stream(engine, stream, rel).unwrap();
        assert_eq!(
            report.changed, 0,
            "{rel}: the rules replay their own decisions"
        );
        records += report.records;
    }
    assert!(records > 6, "the traces hold decisions ({records})");
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn teacher_forced_timing_scores_every_gold_boundary() {
    assert_eq!(classify(Some(3), 3), Timing::Exact);
    assert_eq!(classify(Some(2), 3), Timing::WithinOne);
    assert_eq!(classify(Some(4), 3), Timing::WithinOne);
    assert_eq!(classify(Some(0), 3), Timing::Early);
    assert_eq!(classify(Some(6), 3), Timing::Late);
    assert_eq!(classify(None, 3), Timing::Never);
    let (engines, data) = setup(&[Agent::ContextFlow], 30);
    let dir = DataDir::open(&data_dir()).unwrap();
    let report = align(
        engines.get(Agent::ContextFlow),
        &data,
        &dir,
        &BeliefConfig::default(),
        None,
    )
    .unwrap();
    assert_eq!(report.instructions, 30);
    let gold_boundaries: usize = data
        .episodes
        .iter()
        .filter_map(|e| e.episode.sub_instructions.as_ref())
        .map(|s| s.len() - 1)
        .sum();
    let (people, timings) = report.fgr2r.split_last().unwrap();
    for r in timings {
        assert_eq!(
            r.boundaries, gold_boundaries,
            "{}: every gold boundary is scored",
            r.name
        );
        assert_eq!(
            r.exact + r.within_one + r.early + r.late + r.never,
            r.boundaries
        );
        assert!(r.stage_correct <= r.viewpoints);
    }
    // The last row is people: LAR2R's annotators against FGR2R's, on the
    // boundaries LAR2R tied a later word to. It places each one somewhere,
    // and two annotations of one route agree more often than any timing
    // that reads no annotation.
    assert_eq!(people.name, PEOPLE_ROW);
    assert!(people.boundaries <= gold_boundaries && people.boundaries * 10 >= gold_boundaries * 9);
    assert_eq!(people.never, 0);
    assert_eq!(
        people.exact + people.within_one + people.early + people.late,
        people.boundaries
    );
    let proportional = report
        .fgr2r
        .iter()
        .find(|r| r.name == "proportional")
        .unwrap();
    assert!(
        people.viewpoints > 0 && people.viewpoints <= proportional.viewpoints,
        "people's stage accuracy is scored where LAR2R places every boundary"
    );
    assert!(people.stage_correct <= people.viewpoints);
    assert!(
        people.exact as f64 / people.boundaries as f64
            > proportional.exact as f64 / proportional.boundaries as f64,
        "{people:?} {proportional:?}"
    );
    assert_eq!(
        proportional.never, 0,
        "a reference timing promotes every boundary"
    );
    assert!(!report.lar2r.is_empty(), "val_seen has LAR2R");
    // Where the next stage's words begin is mostly one past the last
    // viewpoint tied to a stage's words: the same promotions are early
    // against it more often, late less often.
    assert_eq!(report.lar2r_next.len(), report.lar2r.len());
    for (last, next) in report.lar2r.iter().zip(&report.lar2r_next) {
        assert_eq!(last.name, next.name);
        assert_eq!(
            next.exact + next.within_one + next.early + next.late + next.never,
            next.boundaries
        );
    }
    let share =
        |r: &contextflow_harness::align::TimingRow, x: usize| x as f64 / r.boundaries as f64;
    let (last, next) = (&report.lar2r[1], &report.lar2r_next[1]);
    assert!(
        share(next, next.early) > share(last, last.early),
        "{last:?} {next:?}"
    );
    assert!(
        share(next, next.late) < share(last, last.late),
        "{last:?} {next:?}"
    );
    // Every stage of every scored instruction is counted once, a stop
    // stage per instruction; an instruction's stages all have words, so
    // the route names its targets more often than not, and the stop
    // stage, which the instantiator gives a target to check, almost
    // always names one.
    let g = report.grounding;
    for k in [g.route, g.stop] {
        assert_eq!(k.no_target + k.perceived + k.never_perceived, k.stages);
    }
    assert_eq!(g.stop.stages, 30);
    assert!(g.route.stages >= 30, "{g:?}");
    assert!(g.route.no_target * 2 < g.route.stages, "{g:?}");
    assert!(g.stop.no_target * 5 < g.stop.stages, "{g:?}");
    assert!(
        g.route.perceived > 0 && g.route.never_perceived > 0,
        "{g:?}"
    );
    let names: Vec<&str> = report.fgr2r.iter().map(|r| r.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "contextflow",
            "contextflow without belief",
            "belief: prior only",
            "belief: evidence only",
            "proportional",
            "one per step",
            "belief's own timing",
            "belief's own timing: prior only",
            "belief's own timing: evidence only",
            PEOPLE_ROW
        ]
    );
    // The belief's own timing reaches a stage no later than the layer does:
    // once the layer promotes, the stages before carry no mass.
    for e in data.episodes.iter().take(10) {
        let (layer, own) = teacher_forced(
            engines.get(Agent::ContextFlow),
            &data,
            e,
            &BeliefConfig::default(),
            None,
        )
        .unwrap();
        for (j, (l, b)) in layer.promoted.iter().zip(&own.promoted).enumerate() {
            if let Some(l) = l {
                assert!(
                    b.is_some_and(|b| b <= *l),
                    "{} stage {}: layer at {l}, belief at {b:?}",
                    e.episode.id,
                    j + 1
                );
            }
        }
    }
    // Same inputs, same report.
    assert_eq!(
        report,
        align(
            engines.get(Agent::ContextFlow),
            &data,
            &dir,
            &BeliefConfig::default(),
            None
        )
        .unwrap()
    );
}
