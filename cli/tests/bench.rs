//! The benchmark commands end to end: the same bytes whatever the thread
//! count, shards that merge into the unsharded run, and clear usage errors.

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn run(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_contextflow"))
        .args(args)
        .current_dir(root())
        .output()
        .expect("binary runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// A scratch path for a command's `--out` (not created: the command makes
/// it); the folder it is in is removed when the guard drops.
fn tmp(tag: &str) -> (tempfile::TempDir, PathBuf) {
    let d = tempfile::Builder::new()
        .prefix(&format!("contextflow-bench-{tag}-"))
        .tempdir()
        .expect("temp dir");
    let out = d.path().join("out");
    (d, out)
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn results_are_identical_whatever_the_thread_count_and_shards_merge_back() {
    let agents = "contextflow,exec-driven,full-replan,no-promote";
    let ((_g1, one), (_g2, two)) = (tmp("j1"), tmp("j2"));
    let common = [
        "bench",
        "--generate",
        "6",
        "--seed",
        "5",
        "--agents",
        agents,
        "-q",
        "--traces",
        "contextflow",
    ];
    let mut a = common.to_vec();
    a.extend(["-j", "1", "--out", one.to_str().unwrap()]);
    let (code, tables, err) = run(&a);
    assert_eq!(code, 0, "{err}");
    assert!(tables.contains("| contextflow |"), "{tables}");
    let mut b = common.to_vec();
    b.extend(["-j", "2", "--out", two.to_str().unwrap()]);
    assert_eq!(run(&b).0, 0);
    for f in ["tables.md", "bench.json", "episodes.jsonl"] {
        assert_eq!(
            read(&one.join(f)),
            read(&two.join(f)),
            "{f} differs between -j 1 and -j 2"
        );
    }
    let trace = "traces/native/seed-5/native-0000/contextflow.jsonl";
    assert_eq!(read(&one.join(trace)), read(&two.join(trace)));
    // 12 episodes x 4 agents.
    assert_eq!(read(&one.join("episodes.jsonl")).lines().count(), 48);
    // The bench report links every traced episode to a board page that exists.
    let page = one.join("report/index.html");
    let (code, _, err) = run(&[
        "report",
        "--bench",
        one.to_str().unwrap(),
        "-o",
        page.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let html = read(&page);
    assert!(html.contains("<td>full-replan</td>") && html.contains("within-type SR: handoff"));
    let links: Vec<&str> = html
        .split("href=\"")
        .skip(1)
        .map(|l| &l[..l.find('"').unwrap()])
        .collect();
    assert_eq!(links.len(), 12, "one board per contextflow episode");
    for l in links {
        assert!(
            read(&one.join("report").join(l)).contains("ContextFlow board"),
            "{l}"
        );
    }
    // Three shards cover the run exactly once; merged, they give the same tables.
    let (mut dirs, mut guards) = (vec![], vec![]);
    for i in 0..3 {
        let (guard, d) = tmp(&format!("shard{i}"));
        guards.push(guard);
        let shard = format!("{i}/3");
        let mut s = common.to_vec();
        s.extend(["--shard", &shard, "--out", d.to_str().unwrap()]);
        let (code, _, err) = run(&s);
        assert_eq!(code, 0, "{err}");
        dirs.push(d);
    }
    let (_gm, merged) = tmp("merged");
    let mut m = vec!["merge"];
    m.extend(dirs.iter().map(|d| d.to_str().unwrap()));
    m.extend(["--out", merged.to_str().unwrap()]);
    let (code, _, err) = run(&m);
    assert_eq!(code, 0, "{err}");
    for f in ["tables.md", "episodes.jsonl"] {
        assert_eq!(
            read(&one.join(f)),
            read(&merged.join(f)),
            "merged {f} differs from the unsharded run"
        );
    }
}

/// The main job leads with generated episodes and their standard errors,
/// and says the shipped splits are examples.
#[test]
fn the_main_job_leads_with_a_paired_headline() {
    let (_g, dir) = tmp("headline");
    let (code, tables, err) = run(&[
        "bench",
        "--split",
        "native",
        "--agents",
        "contextflow,exec-driven,no-promote",
        "--headline",
        "6",
        "--traces",
        "none",
        "-q",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let headline = tables
        .find("## Headline: 6 generated episodes per split (seed 101), paired")
        .unwrap_or_else(|| panic!("no headline first:\n{tables}"));
    let shipped = tables
        .find("### native split, shipped (30 episodes)")
        .expect("shipped");
    assert!(headline < shipped, "{tables}");
    assert!(tables.contains("one episode is 3.3 points"), "{tables}");
    // The headline runs the layer and the baselines asked for, not ablations.
    let report: serde_json::Value =
        serde_json::from_str(&read(&dir.join("headline/bench.json"))).expect("json");
    assert_eq!(
        report["agents"],
        serde_json::json!(["contextflow", "exec-driven"])
    );
    let lead = &report["leads"][0];
    assert_eq!(lead["episodes"], 6);
    assert_eq!(lead["against"], "exec-driven");
    // Its row in the printed table is the report's own figures.
    let row = format!(
        "| native | 6 | {:.1} ± {:.1}% | exec-driven | {:.1} ± {:.1}% | {:+.1} ± {:.1} points |",
        100.0 * lead["sr"].as_f64().unwrap(),
        100.0 * lead["sr_se"].as_f64().unwrap(),
        100.0 * lead["against_sr"].as_f64().unwrap(),
        100.0 * lead["against_se"].as_f64().unwrap(),
        100.0 * lead["lead"].as_f64().unwrap(),
        100.0 * lead["lead_se"].as_f64().unwrap(),
    );
    assert!(tables[headline..shipped].contains(&row), "{row}\n{tables}");
    // The shipped run carries its own (wide) paired leads at the end.
    assert!(tables[shipped..].contains("| native | 30 |"), "{tables}");
    // --headline 0 is the shipped run alone.
    let (code, tables, err) = run(&[
        "bench",
        "--split",
        "native",
        "--agents",
        "contextflow,exec-driven",
        "--headline",
        "0",
        "--traces",
        "none",
        "-q",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(!tables.contains("## Headline"), "{tables}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_shipped_splits_have_the_papers_sizes_and_types() {
    let classes = contextflow_sim::scene::ClassTable::embedded();
    let native = contextflow_sim::episodes::Split::load(&root().join("sim/splits/native.yaml"))
        .expect("native");
    let stress = contextflow_sim::episodes::Split::load(&root().join("sim/splits/stress.yaml"))
        .expect("stress");
    assert_eq!(native.episodes.len(), 30);
    assert_eq!(stress.episodes.len(), 30);
    let count = |t: &str| {
        stress
            .episodes
            .iter()
            .filter(|e| e.diagnostic.as_deref() == Some(t))
            .count()
    };
    assert_eq!(
        [
            count("handoff"),
            count("promotion"),
            count("repair"),
            count("executor_context")
        ],
        [8, 9, 7, 6]
    );
    // The files are what the generator draws today (digests match, same text).
    assert_eq!(
        contextflow_sim::episodes::draw(
            contextflow_sim::episodes::SplitKind::Native,
            30,
            1,
            &classes
        )
        .to_yaml(),
        read(&root().join("sim/splits/native.yaml"))
    );
    for e in native.episodes.iter().chain(&stress.episodes) {
        e.world(&classes)
            .expect("house regenerates with its digest");
    }
    for e in &stress.episodes {
        assert!(
            e.original.is_some(),
            "{}: a stress episode keeps the native instruction it rewrites",
            e.id
        );
    }
}

#[test]
fn usage_errors_say_what_was_expected() {
    let (code, _, err) = run(&["bench", "--split", "nativ"]);
    assert_eq!(code, 2);
    assert!(err.contains("expected native, stress or all"), "{err}");
    let (code, _, err) = run(&["bench", "--agents", "contextflo"]);
    assert_eq!(code, 2);
    assert!(err.contains("unknown agent `contextflo`"), "{err}");
    let (code, _, err) = run(&["bench", "--shard", "3/3"]);
    assert_eq!(code, 2);
    assert!(err.contains("expected I/N"), "{err}");
    let (code, _, err) = run(&["run", "--episode", "native-9999"]);
    assert_eq!(code, 2);
    assert!(err.contains("no episode `native-9999`"), "{err}");
    let (code, _, err) = run(&["merge", "/nonexistent-dir"]);
    assert_eq!(code, 2);
    assert!(err.contains("episodes.jsonl"), "{err}");
    let (code, _, err) = run(&["bench", "--map", "ground-truth"]);
    assert_eq!(code, 2);
    assert!(
        err.contains("unknown map `ground-truth`: expected `observed`"),
        "{err}"
    );
    let (code, _, err) = run(&["run", "--episode", "0", "--odometry-noise=-1"]);
    assert_eq!(code, 2);
    assert!(err.contains("not a non-negative number"), "{err}");
    let (code, _, err) = run(&["bench", "--env", "r2r", "--data", "x", "--map", "true"]);
    assert_eq!(code, 2);
    assert!(err.contains("go with --env houses"), "{err}");
}

/// `bench --env r2r`, `run --env r2r`, `align` and a report page of a graph
/// trace, on the real data in `../shared/data` (read-only).
#[test]
fn the_r2r_commands_run_on_the_public_files() {
    let (_g, out) = tmp("r2r");
    let o = out.to_str().unwrap();
    let (code, stdout, stderr) = run(&[
        "bench",
        "--env",
        "r2r",
        "--data",
        "../shared/data",
        "--split",
        "val_seen",
        "--limit",
        "9",
        "--agents",
        "contextflow,exec-driven,reference",
        "--out",
        o,
        "-q",
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(
        stdout.contains("### R2R val_seen (9 instructions"),
        "{stdout}"
    );
    for agent in ["contextflow", "exec-driven", "random", "oracle"] {
        assert!(
            stdout.contains(&format!("| {agent} |")),
            "{agent}: {stdout}"
        );
    }
    assert!(stdout.contains("| oracle | 100.0% ± 0.0 |"), "{stdout}");
    assert_eq!(read(&out.join("episodes.jsonl")).lines().count(), 36);
    let trace = out.join("traces/r2r-val_seen/5593_0/contextflow.jsonl");
    assert!(trace.exists(), "the layer's runs are traced");
    let page = out.join("page.html");
    let (code, _, stderr) = run(&[
        "report",
        trace.to_str().unwrap(),
        "-o",
        page.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    let html = read(&page);
    assert!(
        html.contains("<circle") && html.contains("id=\"traj\""),
        "the floor is drawn with the trajectory overlay"
    );
    let (code, _, stderr) = run(&["report", "--bench", o, "-o", page.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(stderr.contains("is an R2R run"), "{stderr}");

    let (code, stdout, stderr) = run(&[
        "run",
        "--env",
        "r2r",
        "--data",
        "../shared/data",
        "--episode",
        "5593_2",
        "--agent",
        "oracle",
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(
        stdout.contains("oracle: Success, NE 0.00 m, SPL 1.000"),
        "{stdout}"
    );
    let (code, stdout, stderr) = run(&[
        "align",
        "--data",
        "../shared/data",
        "--limit",
        "12",
        "--json",
    ]);
    assert_eq!(code, 0, "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&stdout).expect("json");
    assert_eq!(v["instructions"], 12);
    assert_eq!(v["fgr2r"].as_array().unwrap().len(), 10);
    assert_eq!(v["fgr2r"][0]["name"], "contextflow");
    assert_eq!(v["fgr2r"][1]["name"], "contextflow without belief");
    assert_eq!(v["fgr2r"][6]["name"], "belief's own timing");
    assert_eq!(v["fgr2r"][9]["name"], "people: LAR2R against FGR2R");

    for (args, says) in [
        (vec!["bench", "--env", "r2r"], "needs --data DIR"),
        (vec!["bench", "--env", "mars"], "unknown --env `mars`"),
        (
            vec!["bench", "--agents", "oracle"],
            "reference agent of --env r2r only",
        ),
        (
            vec![
                "run",
                "--env",
                "r2r",
                "--data",
                "../shared/data",
                "--episode",
                "nope",
            ],
            "no episode `nope`",
        ),
        (
            vec![
                "bench",
                "--env",
                "r2r",
                "--data",
                "../shared/data",
                "--split",
                "val_unseen",
            ],
            "no split `val_unseen`",
        ),
        (
            vec!["bench", "--env", "r2r", "--data", "/nonexistent"],
            "missing",
        ),
    ] {
        let (code, _, stderr) = run(&args);
        assert_eq!(code, 2, "{args:?}: {stderr}");
        assert!(stderr.contains(says), "{args:?}: {stderr}");
    }
    std::fs::remove_dir_all(&out).unwrap();
}

/// The fault study: one run per rate, its tables and figure, and a page of
/// them from `report --bench`.
#[test]
fn the_fault_study_sweeps_its_rates_and_draws_them() {
    let (_g, out) = tmp("faults");
    let o = out.to_str().unwrap();
    let (code, stdout, stderr) = run(&[
        "bench",
        "--env",
        "r2r",
        "--data",
        "../shared/data",
        "--limit",
        "12",
        "--agents",
        "contextflow,baselines",
        "--fault-rate",
        "0.3,0",
        "--out",
        o,
        "-q",
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(
        stdout.contains("### Fault study: R2R val_seen (12 instructions"),
        "{stdout}"
    );
    assert!(stdout.contains("| Method | 0% | 30% | Drop |"), "{stdout}");
    for rate in ["rate-00", "rate-30"] {
        let lines = read(&out.join(rate).join("episodes.jsonl")).lines().count();
        assert_eq!(lines, 36, "{rate}");
    }
    let json: serde_json::Value = serde_json::from_str(&read(&out.join("faults.json"))).unwrap();
    assert_eq!(json["format"], "contextflow-r2r-faults/1");
    assert_eq!(json["rows"].as_array().unwrap().len(), 6);
    let page = out.join("study.html");
    let (code, _, stderr) = run(&["report", "--bench", o, "-o", page.to_str().unwrap()]);
    assert_eq!(code, 0, "{stderr}");
    let html = read(&page);
    assert!(
        html.contains("<svg") && html.contains("<td>exec-driven</td>"),
        "{html}"
    );

    let study = [
        "bench",
        "--env",
        "r2r",
        "--data",
        "../shared/data",
        "--fault-rate",
    ];
    for (args, says) in [
        (&["1.5"][..], "1.5 is outside 0 to 1"),
        (&["often"], "`often` is not a rate"),
        (
            &["0.1", "--first-move-given"],
            "--first-move-given and --claim-unseen-targets are diagnostics",
        ),
        (
            &["0.1", "--claim-unseen-targets"],
            "--first-move-given and --claim-unseen-targets are diagnostics",
        ),
    ] {
        let (code, _, stderr) = run(&[&study[..], args].concat());
        assert_eq!(code, 2, "{stderr}");
        assert!(stderr.contains(says), "{stderr}");
    }
    for houses in [
        &["bench", "--fault-rate", "0.1"][..],
        &["bench", "--first-move-given", "-q"],
        &["bench", "--claim-unseen-targets", "-q"],
    ] {
        let (code, _, stderr) = run(houses);
        assert_eq!(code, 2);
        assert!(
            stderr.contains(
                "--fault-rate, --first-move-given and --claim-unseen-targets go with --env r2r"
            ),
            "{stderr}"
        );
    }
    std::fs::remove_dir_all(&out).unwrap();
}

/// `handoffs` reads the same judgement from the traces that the benchmark's
/// audit counted live: its totals equal the runs' `support` counts; and
/// `budget-outs` finds the same budget-outs as the scores.
#[test]
fn handoffs_from_the_traces_agree_with_the_audit() {
    let (_g, out) = tmp("handoffs");
    let (code, _, err) = run(&[
        "bench",
        "--generate",
        "8",
        "--seed",
        "7",
        "--split",
        "native",
        "--agents",
        "contextflow",
        "-q",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let (mut handoffs, mut unsupported) = (0u64, 0u64);
    for line in read(&out.join("episodes.jsonl")).lines() {
        let v: serde_json::Value = serde_json::from_str(line).expect("episode line");
        handoffs += v["support"]["handoffs"].as_u64().expect("handoffs");
        unsupported += v["support"]["unsupported"].as_u64().expect("unsupported");
    }
    assert!(handoffs > 0, "the episodes judged some handoffs");
    let (code, table, err) = run(&["handoffs", out.join("traces").to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(table.starts_with("8 traces;"), "{table}");
    let all = table
        .lines()
        .find(|l| l.starts_with("| **all** |"))
        .unwrap_or_else(|| panic!("no total row: {table}"));
    let cells: Vec<&str> = all.split('|').map(str::trim).collect();
    assert_eq!(cells[3], handoffs.to_string(), "{all}");
    assert_eq!(cells[4], unsupported.to_string(), "{all}");
    let (code, _, err) = run(&["handoffs", "/nonexistent/traces"]);
    assert_ne!(code, 0);
    assert!(err.contains("/nonexistent/traces"), "{err}");

    // `budget-outs` finds exactly the runs the bench scored as budget-outs,
    // and puts each in one class.
    let budget = read(&out.join("episodes.jsonl"))
        .lines()
        .filter(|l| l.contains(r#""outcome":"budget""#))
        .count();
    let (code, table, err) = run(&["budget-outs", out.join("traces").to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(
        table.starts_with(&format!(
            "8 traces: {} stopped, {budget} ran out of steps",
            8 - budget
        )),
        "{table}"
    );
    let classed: usize = table
        .lines()
        .filter(|l| l.starts_with("| before") || l.starts_with("| on the"))
        .map(|l| {
            l.split('|')
                .nth(3)
                .unwrap()
                .trim()
                .parse::<usize>()
                .unwrap()
        })
        .sum();
    assert_eq!(classed, budget, "{table}");
    let (code, _, err) = run(&["budget-outs", "/nonexistent/traces"]);
    assert_ne!(code, 0);
    assert!(
        err.contains("no decision traces") || err.contains("/nonexistent/traces"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&out);
}

/// `--belief FILE` changes the aligned agents' stage belief on top of the
/// world's own (the houses' stage means stay 4x R2R's), the trace header
/// records what ran so `replay` recomputes it, and a misspelt field is
/// refused before any episode runs.
#[test]
fn a_belief_file_overrides_the_worlds_belief_and_is_recorded() {
    let (g, out) = tmp("belief");
    let file = g.path().join("prior.json");
    std::fs::write(&file, r#"{"sources": "prior"}"#).expect("write");
    let args = |out: &Path, file: &Path| {
        [
            "bench",
            "--generate",
            "1",
            "--seed",
            "5",
            "--agents",
            "contextflow",
            "-q",
            "--out",
            out.to_str().unwrap(),
            "--belief",
            file.to_str().unwrap(),
        ]
        .map(String::from)
    };
    let a = args(&out, &file);
    let (code, _, err) = run(&a.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(code, 0, "{err}");
    let trace = out.join("traces/native/seed-5/native-0000/contextflow.jsonl");
    let header: serde_json::Value =
        serde_json::from_str(read(&trace).lines().next().expect("header")).expect("json");
    assert_eq!(header["belief"]["sources"], "prior");
    assert_eq!(header["belief"]["durations"]["exit"]["mean_m"], 6.4);

    std::fs::write(&file, r#"{"sorces": "prior"}"#).expect("write");
    let (_g2, out2) = tmp("belief-bad");
    let a = args(&out2, &file);
    let (code, _, err) = run(&a.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("prior.json") && err.contains("unknown field `sorces`"),
        "{err}"
    );
    assert!(!out2.join("episodes.jsonl").exists(), "nothing ran");
}

/// `run --belief FILE` is the same override as bench's: recorded in the
/// trace header; refused for an agent without a belief.
#[test]
fn run_takes_a_belief_file_for_an_aligned_agent_only() {
    let (g, _) = tmp("run-belief");
    let file = g.path().join("prior.json");
    std::fs::write(&file, r#"{"sources": "prior"}"#).expect("write");
    let trace = g.path().join("demo.jsonl");
    let (f, t) = (file.to_str().unwrap(), trace.to_str().unwrap());
    let (code, _, err) = run(&["run", "--demo", "--belief", f, "--trace", t]);
    assert_eq!(code, 0, "{err}");
    let header: serde_json::Value =
        serde_json::from_str(read(&trace).lines().next().expect("header")).expect("json");
    assert_eq!(header["belief"]["sources"], "prior");
    assert_eq!(header["belief"]["durations"]["exit"]["mean_m"], 6.4);

    let (code, _, err) = run(&["run", "--demo", "--agent", "exec-driven", "--belief", f]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("exec-driven has no alignment layer") && err.contains("--belief"),
        "{err}"
    );
}
