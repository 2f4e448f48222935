//! The fault study on R2R's val_seen (reads `../shared/data`): honest
//! followers walk the annotated route, faults come at the rate asked for,
//! every agent meets the same first fault, and the runs repeat exactly.

use contextflow::project::Project;
use contextflow_harness::agents::{Agent, Engines};
use contextflow_harness::bench::Traces;
use contextflow_harness::fault_study::FaultStudy;
use contextflow_harness::r2r::{aggregate, run, FaultRun, R2rData, R2rOptions, R2rResult};
use std::path::{Path, PathBuf};

const AGENTS: [Agent; 3] = [Agent::ContextFlow, Agent::ExecDriven, Agent::FullReplan];
const INSTRUCTIONS: usize = 40;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn setup() -> (Engines, R2rData) {
    let project = Project::locate(Some(&root()));
    let engines = Engines::load(&project, None, &AGENTS).expect("engines");
    let data = R2rData::load(
        &root().join("../shared/data"),
        "val_seen",
        Some(INSTRUCTIONS),
        &project.ontology().unwrap(),
    )
    .expect("val_seen reads");
    assert!(data
        .episodes
        .iter()
        .all(|e| e.episode.sub_instructions.is_some()));
    (engines, data)
}

/// A run at `rate` (`None`: the benchmark, not the study), in memory.
fn options(rate: Option<f64>, traces: Traces) -> R2rOptions {
    R2rOptions {
        threads: 2,
        out: None,
        traces,
        progress: false,
        repairs: Default::default(),
        belief: Default::default(),
        faults: rate.map(|rate| FaultRun { rate, lar2r: None }),
        first_move_given: false,
        claim_unseen_targets: false,
    }
}

fn study(engines: &Engines, data: &R2rData, rate: f64) -> Vec<R2rResult> {
    run(data, &AGENTS, engines, &options(Some(rate), Traces::None)).expect("the study runs")
}

fn sr(results: &[R2rResult], agent: Agent) -> f64 {
    let of: Vec<&R2rResult> = results.iter().filter(|r| r.agent == agent).collect();
    of.iter().filter(|r| r.metrics.success).count() as f64 / of.len() as f64
}

#[test]
fn honest_followers_walk_the_annotated_route_and_faults_cost_the_executor_driven_agent() {
    let (engines, data) = setup();
    let honest = study(&engines, &data, 0.0);
    assert!(honest.iter().all(|r| r.faults.is_empty()));
    // Trusting every claim of an honest follower retraces the reference path.
    let exec = sr(&honest, Agent::ExecDriven);
    assert!(exec >= 0.9, "exec-driven SR {exec} with honest followers");
    let on_reference = honest
        .iter()
        .filter(|r| r.agent == Agent::ExecDriven)
        .filter(|r| r.path == data.episodes[r.index].episode.path)
        .count();
    assert!(on_reference >= INSTRUCTIONS * 8 / 10, "{on_reference}");

    let faulty = study(&engines, &data, 1.0);
    for r in faulty.iter().filter(|r| r.agent == Agent::ExecDriven) {
        // Every run of a follower faults: at least the first stage's.
        assert!(!r.faults.is_empty(), "{}", r.episode);
    }
    assert!(sr(&faulty, Agent::ExecDriven) < exec - 0.3);
}

#[test]
fn every_agent_meets_the_same_first_fault_and_the_study_repeats_exactly() {
    let (engines, data) = setup();
    // Every run faults at rate 1: the first is the first stage's, from the start.
    let every = study(&engines, &data, 1.0);
    for i in 0..data.episodes.len() {
        let first: Vec<Option<&String>> = every
            .iter()
            .filter(|r| r.index == i)
            .map(|r| r.faults.first())
            .collect();
        assert!(first.windows(2).all(|w| w[0] == w[1]), "{i}: {first:?}");
    }
    let a = study(&engines, &data, 0.5);
    assert_eq!(a, study(&engines, &data, 0.5));

    let report = aggregate(&data, a.clone());
    let s = FaultStudy::new(
        "val_seen",
        report.instructions,
        report.buildings,
        &[(0.5, a.clone())],
    );
    let md = s.markdown();
    assert!(
        md.contains("| exec-driven |") && md.contains("SR lead, paired"),
        "{md}"
    );
    // Every run is in exactly one group of the faults it met, and a group's
    // SR is its runs' (the `none` group: runs whose every report was true).
    assert!(md.contains("SR at 50% by the faults a run met"), "{md}");
    for agent in AGENTS {
        let runs: Vec<_> = a.iter().filter(|r| r.agent == agent).collect();
        let groups: Vec<_> = s.by_fault.iter().filter(|g| g.agent == agent).collect();
        assert_eq!(groups.iter().map(|g| g.episodes).sum::<usize>(), runs.len());
        let clean: Vec<_> = runs.iter().filter(|r| r.faults.is_empty()).collect();
        let none = groups.iter().find(|g| g.met == "none").unwrap();
        assert_eq!(none.episodes, clean.len());
        let won = clean.iter().filter(|r| r.metrics.success).count();
        assert_eq!(none.sr, won as f64 / clean.len().max(1) as f64);
    }
    let svg = s.svg();
    assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
    assert_eq!(svg.matches("<polyline").count(), 3 * AGENTS.len());
}

/// The detector tables count every report once, by its truth: at 0% every
/// report is true; exec-driven takes every claim at its word; at rate 1 the
/// first run of every stage faults, and the faults a run met are the faulty
/// reports and cuts it made.
#[test]
fn every_report_is_judged_once_against_its_truth() {
    let (engines, data) = setup();
    let honest = study(&engines, &data, 0.0);
    for r in &honest {
        let d = r.detection.as_ref().expect("a study run is judged");
        assert!(d.reports.iter().all(|x| x.truth == "true"), "{}", r.episode);
        assert!(d.stages >= 1, "{}", r.episode);
    }
    let s = FaultStudy::new("val_seen", data.episodes.len(), 1, &[(0.0, honest.clone())]);
    let exec = s
        .detector
        .iter()
        .find(|t| t.agent == Agent::ExecDriven)
        .expect("exec-driven's table");
    assert!(exec.true_claims > 0);
    assert_eq!(
        exec.true_claims_rejected, 0,
        "exec-driven takes every claim"
    );
    assert_eq!(
        exec.early_promotions, 0,
        "a baseline never cuts an executor short"
    );
    let layer = s
        .detector
        .iter()
        .find(|t| t.agent == Agent::ContextFlow)
        .expect("the layer's table");
    // Every report lands in one cell of the matrix.
    let cells: usize = layer.reports.values().flat_map(|m| m.values()).sum();
    let judged: usize = honest
        .iter()
        .filter(|r| r.agent == Agent::ContextFlow)
        .map(|r| r.detection.as_ref().map_or(0, |d| d.reports.len()))
        .sum();
    assert_eq!(cells, judged);
    assert_eq!(layer.true_reports, judged);
    let md = s.markdown();
    assert!(
        md.contains("The agents as detectors") && md.contains("| true succeeded |"),
        "{md}"
    );

    let every = study(&engines, &data, 1.0);
    for r in &every {
        let d = r.detection.as_ref().expect("judged");
        let faulty = d.reports.iter().filter(|x| x.truth != "true").count()
            + d.cuts.iter().filter(|x| x.truth != "true").count();
        // A fault is committed once per run; its run ends in a report or a cut.
        assert!(
            faulty <= r.faults.len(),
            "{}: {faulty} > {:?}",
            r.episode,
            r.faults
        );
        assert!(!r.faults.is_empty());
    }
}

/// The oracle monitor, told the truth of every report, takes every true
/// claim and no faulty one, and hands no stage on while a follower without
/// a fault still walks; outside the fault study it is refused.
#[test]
fn the_oracle_monitor_takes_every_true_claim_and_no_faulty_one() {
    let project = Project::locate(Some(&root()));
    let oracle = [Agent::OracleMonitor];
    let engines = Engines::load(&project, None, &oracle).expect("engines");
    let (_, data) = setup();
    let run_at = |rate: f64| {
        run(
            &data,
            &oracle,
            &engines,
            &options(Some(rate), Traces::Aligned),
        )
        .expect("the study runs")
    };
    for rate in [0.0, 0.5] {
        let rs = run_at(rate);
        let s = FaultStudy::new("val_seen", data.episodes.len(), 1, &[(rate, rs.clone())]);
        let t = &s.detector[0];
        assert_eq!(t.true_claims_rejected, 0, "at {rate}: {t:?}");
        assert_eq!(
            t.faulty_claims_rejected, t.faulty_claims,
            "at {rate}: {t:?}"
        );
        for r in &rs {
            let d = r.detection.as_ref().expect("judged");
            // A cut short while walking is of a follower that faults.
            assert!(
                d.cuts
                    .iter()
                    .all(|c| c.truth != "true" || c.response != "advance" || c.timing != "early"),
                "{}: {:?}",
                r.episode,
                d.cuts
            );
        }
    }
    // Only the study knows the truth it is told.
    let err = run(&data, &oracle, &engines, &options(None, Traces::None)).expect_err("refused");
    assert!(err.contains("fault study"), "{err}");
}
