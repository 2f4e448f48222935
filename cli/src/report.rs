//! HTML reports: one self-contained page per trace (the scene with the
//! trajectory, a step slider, a timeline of updates and the board's panels)
//! and a page per benchmark run (tables, bar charts, links to each traced
//! episode's page). No network, no external scripts or fonts.

use crate::error::{fail, CmdResult};
use contextflow::diag::{Diagnostic, ReadCode, RunCode};
use contextflow::project::Project;
use contextflow::runtime::BoardView;
use contextflow::UpdateKind;
use contextflow_harness::bench;
use contextflow_harness::bench::{Report, SetTable};
use contextflow_harness::fault_study::FORMAT as FAULT_STUDY_FORMAT;
use contextflow_harness::scenes::{scene_of, Scene};
use contextflow_harness::trace_meta::{Place, TraceMeta};
use contextflow_sim::render::{svg, PX};
use std::path::Path;
use std::path::PathBuf;
use std::process::ExitCode;

/// Escapes text for HTML element content and attributes.
pub fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// JSON safe inside a <script> element.
fn script_json<T: serde::Serialize>(v: &T) -> String {
    serde_json::to_string(v)
        .unwrap_or_else(|_| "null".into())
        .replace("</", "<\\/")
}

const STYLE: &str = r#"
body{font:14px/1.4 system-ui,sans-serif;margin:0;background:#fafafa;color:#222}
header{padding:10px 16px;background:#2c3e50;color:#fff}
header h1{font-size:18px;margin:0}
#controls{display:flex;gap:8px;align-items:center;padding:8px 16px;background:#fff;border-bottom:1px solid #ddd}
#step{flex:1}
#timeline{display:block;width:100%;height:26px;background:#fff;border-bottom:1px solid #ddd;cursor:pointer}
.grid{display:grid;grid-template-columns:minmax(300px,45%) 1fr;gap:12px;padding:12px}
#map svg{width:100%;height:auto;border:1px solid #ddd;background:#fff}
section.panel{background:#fff;border:1px solid #ddd;border-radius:4px;padding:6px 10px;margin-bottom:8px}
section.panel h2{font-size:12px;text-transform:uppercase;letter-spacing:.05em;color:#666;margin:0 0 4px}
.span{background:#ffe08a}
.holds{color:#1e7e34}.missing{color:#c0392b}
.fired{color:#1e7e34;font-weight:bold}.tried{color:#888}
table{border-collapse:collapse}td,th{padding:2px 8px;border-bottom:1px solid #eee;text-align:left;vertical-align:top}
code{font-size:12px}
.kind-continue{color:#888}.kind-promote{color:#2980b9}.kind-transfer{color:#8e44ad}.kind-refine{color:#d35400}.kind-repair{color:#c0392b}.kind-complete{color:#1e7e34}
.legend span{margin-right:10px}
.bar{display:inline-block;height:10px;background:#2980b9;vertical-align:middle;margin:0 6px}
"#;

const SCRIPT: &str = r#"
const D = JSON.parse(document.getElementById('data').textContent);
const COL = {continue:'#dddddd', promote:'#2980b9', transfer:'#8e44ad', refine:'#d35400', repair:'#c0392b', complete:'#1e7e34'};
const $ = id => document.getElementById(id);
const e = s => String(s).replace(/&/g,'&amp;').replace(/</g,'&lt;').replace(/>/g,'&gt;');
const slider = $('step');
function parts(ps){ if(!ps.length) return '–'; return ps.map(p => '<span class="'+(p.holds?'holds':'missing')+'">'+(p.holds?'✔ ':'✘ ')+e(p.text)+'</span>').join(' <b>and</b> '); }
function kv(list){ return '<table>'+list.map(([k,v]) => '<tr><td><code>'+e(k)+'</code></td><td>'+e(v)+'</td></tr>').join('')+'</table>'; }
function tx(x){ return (x - D.frame[0]) * D.frame[2] + D.frame[2]; }
function ty(y){ return (D.frame[1] - y) * D.frame[2] + D.frame[2]; }
function render(k){
  const s = D.steps[k];
  slider.value = k;
  $('step-label').textContent = 'step ' + s.step + ' (' + (k+1) + '/' + D.steps.length + ')';
  const ins = D.instruction;
  $('panel-instruction').innerHTML = '<h2>Instruction</h2>' + (s.span ? e(ins.slice(0,s.span[0])) + '<span class="span">' + e(ins.slice(s.span[0], s.span[1])) + '</span>' + e(ins.slice(s.span[1])) : e(ins))
    + '<div>' + s.stages.map(([id,st]) => '<code>'+e(id)+':'+e(st)+'</code>').join(' ') + '</div>';
  const c = s.contract;
  $('panel-contract').innerHTML = '<h2>Active contract</h2>' + (c ? '<div><b>'+e(c.id)+'</b> '+e(c.action||'')+(c.terminal?' (terminal)':'')+' — “'+e(c.goal)+'” · carriers '+e(c.carriers.join(', '))+'</div>'
    + '<div>expected: '+parts(c.expected)+'</div><div>handoff: '+parts(c.handoff)+(c.refined?' (refined)':'')+'</div>'
    + (c.refine.length ? '<div>refine: '+parts(c.refine)+'</div>' : '') : 'none active');
  // A record carries the belief when it changed: the last one stands.
  let b = null;
  for (let i = k; i >= 0 && !b; i--) b = D.steps[i].belief;
  $('panel-belief').innerHTML = '<h2>Stage belief</h2>' + (b && b.length === s.stages.length
    ? s.stages.map(([id], i) => '<div><code>'+e(id)+'</code><span class="bar" style="width:'+Math.round(b[i]*160)+'px"></span>'+b[i].toFixed(2)+'</div>').join('')
    : '– (recorded without a stage belief)');
  $('panel-memory').innerHTML = '<h2>Retrieved memory</h2>' + (s.memory.length ? s.memory.map(m => '<div><code>'+e(m)+'</code></div>').join('') : '–');
  $('panel-evidence').innerHTML = '<h2>Live evidence (packet of step '+s.packet_step+')</h2>' + kv(s.evidence);
  $('panel-executor').innerHTML = '<h2>Executor</h2>' + e(s.executor || 'none') + ' — ' + e(s.executor_status);
  $('panel-factors').innerHTML = '<h2>Alignment factors</h2>' + kv(s.factors);
  $('panel-rows').innerHTML = '<h2>Rows tried</h2>' + s.rows.map(([r,m,f]) => m ? '<div class="fired">⇒ '+e(r)+' fired</div>' : '<div class="tried">· '+e(r)+': '+e(f.join(', '))+'</div>').join('');
  $('panel-update').innerHTML = '<h2>Selected update</h2><div class="kind-'+e(s.update)+'"><b>'+e(s.update)+'</b> '+e(s.update_text)+'</div><div>'+e(s.explanation)+'</div>';
  $('panel-diff').innerHTML = '<h2>Plan diff</h2><div>retained prefix: '+e(s.retained.join(', ')||'–')+'</div><div>revised suffix: '+e(s.revised.join(', ')||'–')+'</div>'
    + (s.activated ? '<div>activated: '+e(s.activated)+'</div>' : '') + (s.reassigned ? '<div>reassigned '+e(s.reassigned[0])+': '+e(s.reassigned[1])+' → '+e(s.reassigned[2])+'</div>' : '')
    + s.changes.map(([st,f,b,a]) => '<div><code>'+e(st)+'.'+e(f)+'</code>: '+e(b)+' → '+e(a)+'</div>').join('');
  const traj = $('traj');
  if (traj) {
    const pts = [];
    for (let i = 0; i <= k; i++) { const p = D.steps[i].pose; if (p) pts.push(tx(p[0]).toFixed(1)+','+ty(p[1]).toFixed(1)); }
    traj.setAttribute('points', pts.join(' '));
    const p = s.pose, a = $('agent');
    if (p && a) { a.setAttribute('cx', tx(p[0])); a.setAttribute('cy', ty(p[1])); }
  }
  const cur = $('cursor'); if (cur) { cur.setAttribute('x', (k / Math.max(1, D.steps.length)) * 1000); }
}
slider.addEventListener('input', () => render(+slider.value));
$('prev').addEventListener('click', () => render(Math.max(0, +slider.value - 1)));
$('next').addEventListener('click', () => render(Math.min(D.steps.length - 1, +slider.value + 1)));
$('next-update').addEventListener('click', () => { const k = +slider.value; for (let i = k + 1; i < D.steps.length; i++) if (D.steps[i].update !== 'continue') return render(i); });
$('timeline').addEventListener('click', ev => { const r = ev.currentTarget.getBoundingClientRect(); render(Math.min(D.steps.length - 1, Math.floor((ev.clientX - r.left) / r.width * D.steps.length))); });
document.addEventListener('keydown', ev => { if (ev.key === 'ArrowRight' || ev.key === 'n') $('next').click(); if (ev.key === 'ArrowLeft' || ev.key === 'p') $('prev').click(); if (ev.key === 'u') $('next-update').click(); });
render(0);
"#;

/// One trace as a self-contained HTML page.
pub fn trace_page(
    view: &BoardView,
    meta: &TraceMeta,
    scene: Option<&Scene>,
    title: &str,
) -> String {
    let n = view.steps.len().max(1);
    let mut timeline = String::new();
    for (k, s) in view.steps.iter().enumerate() {
        if s.update != UpdateKind::Continue {
            let colour = match s.update.name() {
                "promote" => "#2980b9",
                "transfer" => "#8e44ad",
                "refine" => "#d35400",
                "repair" => "#c0392b",
                "complete" => "#1e7e34",
                _ => "#999",
            };
            timeline.push_str(&format!(
                r#"<rect x="{:.1}" y="2" width="{:.1}" height="22" fill="{colour}"><title>step {}: {} — {}</title></rect>"#,
                k as f64 / n as f64 * 1000.0,
                (1000.0 / n as f64).max(3.0),
                s.step,
                esc(s.update.name()),
                esc(&s.update_text)
            ));
        }
    }
    let overlay = r##"<polyline id="traj" points="" fill="none" stroke="#2c3e50" stroke-width="3" stroke-linejoin="round"/><circle id="agent" r="7" fill="#e74c3c" stroke="#fff" stroke-width="2"/></svg>"##;
    let with_overlay = |pic: String| match pic.rfind("</svg>") {
        Some(i) => format!("{}{overlay}{}", &pic[..i], &pic[i + 6..]),
        None => pic,
    };
    let (map, frame) = match scene {
        Some(Scene::House(w)) => {
            let goal = meta.goal.as_ref().and_then(Place::xy);
            let (lo, hi) = w.bounds();
            (
                with_overlay(svg(w, &[], goal)),
                [lo.x as f64, hi.y as f64, PX as f64],
            )
        }
        Some(Scene::Graph(p)) => (with_overlay(p.svg.clone()), p.frame),
        None => (
            "<p>(no scene recorded in this trace)</p>".to_string(),
            [0.0, 0.0, PX as f64],
        ),
    };
    let data = serde_json::json!({
        "instruction": view.instruction,
        "frame": frame,
        "steps": view.steps,
    });
    format!(
        r##"<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>{title}</title><style>{STYLE}</style></head>
<body>
<header><h1>ContextFlow board — {title}</h1><div>rules <code>{rules}</code> · {n} records · <span class="legend"><span class="kind-promote">■ promote</span><span class="kind-transfer">■ transfer</span><span class="kind-refine">■ refine</span><span class="kind-repair">■ repair</span><span class="kind-complete">■ complete</span></span></div></header>
<div id="controls"><button id="prev" title="previous (←)">◀</button><input type="range" id="step" min="0" max="{max}" value="0"><button id="next" title="next (→)">▶</button><button id="next-update" title="next update (u)">next update</button><span id="step-label"></span></div>
<svg id="timeline" viewBox="0 0 1000 26" preserveAspectRatio="none">{timeline}<rect id="cursor" x="0" y="0" width="2" height="26" fill="#000"/></svg>
<div class="grid"><div id="map">{map}</div><div>
<section class="panel" id="panel-instruction"></section>
<section class="panel" id="panel-contract"></section>
<section class="panel" id="panel-belief"></section>
<section class="panel" id="panel-update"></section>
<section class="panel" id="panel-diff"></section>
<section class="panel" id="panel-executor"></section>
<section class="panel" id="panel-factors"></section>
<section class="panel" id="panel-rows"></section>
<section class="panel" id="panel-evidence"></section>
<section class="panel" id="panel-memory"></section>
</div></div>
<script id="data" type="application/json">{json}</script>
<script>{SCRIPT}</script>
</body></html>
"##,
        title = esc(title),
        rules = esc(&view.rules),
        n = view.steps.len(),
        max = view.steps.len().saturating_sub(1),
        json = script_json(&data),
    )
}

fn bars(title: &str, items: &[(String, f64)]) -> String {
    let h = 22.0;
    let mut s = format!(
        r#"<figure><figcaption>{}</figcaption><svg viewBox="0 0 520 {:.0}" width="520" height="{:.0}">"#,
        esc(title),
        items.len() as f64 * h + 4.0,
        items.len() as f64 * h + 4.0
    );
    for (k, (label, v)) in items.iter().enumerate() {
        let y = k as f64 * h + 2.0;
        s.push_str(&format!(
            r##"<text x="0" y="{:.0}" font-size="12">{}</text><rect x="110" y="{y:.0}" width="{:.1}" height="{:.0}" fill="#2c7fb8"/><text x="{:.1}" y="{:.0}" font-size="12">{:.1}%</text>"##,
            y + 15.0,
            esc(label),
            v * 360.0,
            h - 6.0,
            115.0 + v * 360.0,
            y + 15.0,
            v * 100.0
        ));
    }
    s.push_str("</svg></figure>");
    s
}

fn table_html(t: &SetTable) -> String {
    let mut s = String::from("<table><tr><th>Method</th>");
    for h in contextflow_harness::bench::columns(&t.split) {
        s.push_str(&format!("<th>{}</th>", esc(h)));
    }
    s.push_str("</tr>");
    for r in &t.rows {
        s.push_str(&format!("<tr><td>{}</td>", r.agent.name()));
        for c in t.cells(r) {
            s.push_str(&format!("<td>{}</td>", esc(&c)));
        }
        s.push_str("</tr>");
    }
    s.push_str("</table>");
    s
}

/// A benchmark run as a page: tables, bar charts per agent and per
/// diagnostic type, and each episode linked to its board (`boards[i]` is the
/// relative link for `report.episodes[i]`, when it was traced).
pub fn bench_page(report: &Report, boards: &[Option<String>]) -> String {
    let mut body = String::new();
    for t in &report.tables {
        body.push_str(&format!(
            "<h2>{} split, {}</h2>",
            esc(&t.split),
            esc(&t.set)
        ));
        body.push_str(&table_html(t));
        let sr: Vec<(String, f64)> = t
            .rows
            .iter()
            .map(|r| (r.agent.name().to_string(), r.summary.sr))
            .collect();
        body.push_str(&bars("SR per agent", &sr));
        if t.split == "stress" {
            for k in ["handoff", "promotion", "repair", "executor_context"] {
                let items: Vec<(String, f64)> = t
                    .rows
                    .iter()
                    .filter_map(|r| {
                        r.within_type
                            .get(k)
                            .map(|v| (r.agent.name().to_string(), *v))
                    })
                    .collect();
                body.push_str(&bars(&format!("within-type SR: {k}"), &items));
            }
        }
    }
    body.push_str("<h2>Episodes</h2><table><tr><th>split</th><th>set</th><th>episode</th><th>type</th><th>agent</th><th>outcome</th><th>NE</th><th>steps</th><th>board</th></tr>");
    for (r, b) in report.episodes.iter().zip(boards) {
        body.push_str(&format!(
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{:?}</td><td>{:.2}</td><td>{}</td><td>{}</td></tr>",
            esc(&r.split),
            esc(&r.set),
            esc(&r.episode),
            esc(r.diagnostic.as_deref().unwrap_or("")),
            r.agent.name(),
            r.metrics.outcome,
            r.metrics.ne,
            r.metrics.steps,
            b.as_ref()
                .map(|l| format!(r#"<a href="{}">board</a>"#, esc(l)))
                .unwrap_or_default()
        ));
    }
    body.push_str("</table>");
    format!(
        r#"<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>ContextFlow benchmark</title><style>{STYLE} body{{padding:0 16px}} figure{{margin:8px 0}}</style></head>
<body><header><h1>ContextFlow benchmark — {} runs</h1></header>{body}</body></html>
"#,
        report.runs
    )
}

/// The fault study as a page: its figure, then its tables (`faults.md`'s
/// headings and pipe tables; other lines as paragraphs).
pub fn fault_study_page(markdown: &str, svg: &str) -> String {
    let mut body = String::new();
    let mut in_table = false;
    for line in markdown.lines() {
        let is_row = line.starts_with('|');
        if in_table && !is_row {
            body.push_str("</table>");
            in_table = false;
        }
        if is_row {
            let cells: Vec<&str> = line.trim_matches('|').split('|').map(str::trim).collect();
            if cells.iter().all(|c| c.chars().all(|ch| ch == '-')) {
                continue;
            }
            let tag = if in_table { "td" } else { "th" };
            if !in_table {
                body.push_str("<table>");
                in_table = true;
            }
            body.push_str("<tr>");
            for c in cells {
                body.push_str(&format!("<{tag}>{}</{tag}>", esc(c)));
            }
            body.push_str("</tr>");
        } else if let Some(h) = line.strip_prefix("#### ") {
            body.push_str(&format!("<h3>{}</h3>", esc(h)));
        } else if let Some(h) = line.strip_prefix("### ") {
            body.push_str(&format!("<h2>{}</h2>{svg}", esc(h)));
        } else if !line.trim().is_empty() {
            body.push_str(&format!("<p>{}</p>", esc(line)));
        }
    }
    if in_table {
        body.push_str("</table>");
    }
    format!(
        r#"<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>ContextFlow fault study</title><style>{STYLE} body{{padding:0 16px}}</style></head>
<body><header><h1>ContextFlow — the fault study</h1></header>{body}</body></html>
"#
    )
}

pub fn load_trace(path: &Path) -> Result<contextflow::runtime::trace::Trace, Vec<Diagnostic>> {
    let src = contextflow::diag::SourceFile::read(path).map_err(|d| vec![d])?;
    contextflow::runtime::trace::read(&src).map_err(|d| vec![d])
}

pub fn cmd_report(
    project: &Project,
    trace: Option<PathBuf>,
    bench_dir: Option<PathBuf>,
    output: &Path,
) -> CmdResult {
    let write = |p: &Path, text: &str| {
        if let Some(d) = p.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(d).map_err(|e| {
                fail(
                    ReadCode::Io,
                    format!("cannot create `{}`: {e}", d.display()),
                )
            })?;
        }
        std::fs::write(p, text)
            .map_err(|e| fail(ReadCode::Io, format!("cannot write `{}`: {e}", p.display())))
    };
    let engine = project.engine(None)?;
    let page_for = |trace: &Path| -> Result<String, Vec<Diagnostic>> {
        let t = load_trace(trace)?;
        let view = contextflow::runtime::board(&engine, &t, &trace.display().to_string())?;
        let meta =
            TraceMeta::read(&view.meta).map_err(|m| vec![Diagnostic::error(RunCode::Trace, m)])?;
        let scene =
            scene_of(&meta, project.root.as_deref(), &engine.ontology).map_err(|d| vec![d])?;
        let title = format!(
            "{} · {}",
            meta.episode.as_deref().unwrap_or("episode"),
            meta.agent.as_deref().unwrap_or("contextflow")
        );
        Ok(crate::report::trace_page(
            &view,
            &meta,
            scene.as_ref(),
            &title,
        ))
    };
    match (trace, bench_dir) {
        (Some(t), None) => {
            write(output, &page_for(&t)?)?;
            eprintln!("wrote {}", output.display());
        }
        (None, Some(dir)) => {
            let format_of = |file: &str| {
                std::fs::read_to_string(dir.join(file))
                    .ok()
                    .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
                    .and_then(|v| v["format"].as_str().map(str::to_string))
            };
            if format_of("faults.json").as_deref() == Some(FAULT_STUDY_FORMAT) {
                let read = |name: &str| {
                    let p = dir.join(name);
                    std::fs::read_to_string(&p).map_err(|e| {
                        fail(
                            ReadCode::Io,
                            format!("cannot read `{}` of the fault study: {e}", p.display()),
                        )
                    })
                };
                let page = fault_study_page(&read("faults.md")?, &read("faults.svg")?);
                write(output, &page)?;
                eprintln!("wrote {}", output.display());
                return Ok(ExitCode::SUCCESS);
            }
            let format = format_of("bench.json");
            if format.as_deref() == Some("contextflow-r2r-bench/1") {
                return Err(fail(
                    RunCode::Usage,
                    format!(
                        "{} is an R2R run (bench --env r2r): report --bench draws the house benchmark only; its tables are in {}/tables.md, and each trace has a page: contextflow report {}/traces/r2r-SPLIT/EPISODE/contextflow.jsonl -o page.html",
                        dir.display(),
                        dir.display(),
                        dir.display()
                    ),
                ));
            }
            let report =
                bench::merge(std::slice::from_ref(&dir)).map_err(|e| fail(RunCode::Report, e))?;
            let stem = output
                .file_stem()
                .and_then(|s| s.to_str())
                .unwrap_or("report");
            let boards_dir = output.with_file_name(format!("{stem}-boards"));
            let mut links = vec![];
            for r in &report.episodes {
                match &r.trace {
                    Some(rel) => {
                        let name = format!(
                            "{}-{}-{}-{}.html",
                            r.split,
                            r.set,
                            r.episode,
                            r.agent.name()
                        );
                        write(&boards_dir.join(&name), &page_for(&dir.join(rel))?)?;
                        links.push(Some(format!("{stem}-boards/{name}")));
                    }
                    None => links.push(None),
                }
            }
            write(output, &crate::report::bench_page(&report, &links))?;
            eprintln!(
                "wrote {} and {} boards in {}",
                output.display(),
                links.iter().flatten().count(),
                boards_dir.display()
            );
        }
        _ => {
            return Err(fail(
                RunCode::Usage,
                "give a TRACE, or --bench DIR (one of the two)",
            ))
        }
    }
    Ok(ExitCode::SUCCESS)
}
