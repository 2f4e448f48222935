//! Reading rule files: YAML with every position kept, so the compiler can
//! report errors inside expression strings at their real line and column.

use super::*;
use crate::diag::{did_you_mean, Diagnostic, ReadCode, RulesCode, SourceFile};
use crate::lang::parse_expr;
use crate::yamlx;
use std::path::{Path, PathBuf};

impl RuleSet {
    /// Loads a rule file, or every `*.yaml`/`*.yml` file of a directory in name order.
    pub fn load(path: &Path) -> Result<RuleSet, Vec<Diagnostic>> {
        let files = rule_files(path)?;
        let mut sources = vec![];
        for f in &files {
            sources.push(SourceFile::read(f).map_err(|d| vec![d])?);
        }
        RuleSet::from_sources(sources)
    }

    /// Merges rule files already read, in the order given; every error of
    /// every file is returned.
    pub fn from_sources(sources: Vec<SourceFile>) -> Result<RuleSet, Vec<Diagnostic>> {
        let mut diags = vec![];
        let mut set = RuleSet {
            name: String::new(),
            sources: vec![],
            hit_policy: HitPolicy::First,
            factors: vec![],
            rows: vec![],
            costs: None,
        };
        let mut policy: Option<(HitPolicy, usize)> = None;
        let mut row_ids = std::collections::HashSet::new();
        for (fi, src) in sources.iter().enumerate() {
            if let Err(d) = load_file(src, fi, &mut set, &mut policy, &mut row_ids, &mut diags) {
                diags.push(d);
            }
        }
        let max = crate::limits::MAX_RULE_ROWS;
        if set.rows.len() > max {
            diags.push(
                Diagnostic::error(
                    ReadCode::TooLarge,
                    format!("the rule set has {} rows (limit {max})", set.rows.len()),
                )
                .in_file(sources.first().map(|s| s.name.as_str()).unwrap_or("rules"))
                .expected(format!("at most {max} rows")),
            );
        }
        set.sources = sources;
        if let Some((p, _)) = policy {
            set.hit_policy = p;
        }
        if set.name.is_empty() {
            set.name = "rules".into();
        }
        if diags.is_empty() {
            Ok(set)
        } else {
            Err(diags)
        }
    }
}

/// The rule files `path` stands for: itself, or a directory's `.yaml` /
/// `.yml` files in name order.
pub fn rule_files(path: &Path) -> Result<Vec<PathBuf>, Vec<Diagnostic>> {
    if path.is_dir() {
        let rd = std::fs::read_dir(path).map_err(|e| {
            vec![Diagnostic::error(
                ReadCode::Io,
                format!("cannot read directory `{}`: {e}", path.display()),
            )]
        })?;
        let mut files: Vec<PathBuf> = rd
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                p.is_file()
                    && matches!(p.extension().and_then(|e| e.to_str()), Some("yaml" | "yml"))
            })
            .collect();
        files.sort();
        if files.is_empty() {
            return Err(vec![Diagnostic::error(
                ReadCode::Io,
                format!("no rule files (*.yaml) in `{}`", path.display()),
            )
            .help("point --rules at a rule file or a directory holding one")]);
        }
        Ok(files)
    } else if path.exists() {
        Ok(vec![path.to_path_buf()])
    } else {
        Err(vec![Diagnostic::error(
            ReadCode::Io,
            format!("`{}` does not exist", path.display()),
        )])
    }
}

fn pos_of(span: &marked_yaml::Span, file: usize) -> Pos {
    match span.start() {
        Some(m) => Pos {
            file,
            line: m.line().max(1),
            column: m.column().max(1),
        },
        None => Pos {
            file,
            line: 1,
            column: 1,
        },
    }
}

fn load_file(
    src: &SourceFile,
    fi: usize,
    set: &mut RuleSet,
    policy: &mut Option<(HitPolicy, usize)>,
    row_ids: &mut std::collections::HashSet<String>,
    diags: &mut Vec<Diagnostic>,
) -> Result<(), Diagnostic> {
    let root = yamlx::parse(src)?;
    let map = yamlx::as_map(src, &root, "a rule file")?;
    yamlx::check_keys(
        src,
        map,
        &["version", "name", "hit_policy", "costs", "factors", "rows"],
        "a rule file",
        diags,
    );
    if let Some(v) = map.get_scalar("version") {
        if v.as_str() != "1" {
            diags.push(yamlx::at(
                Diagnostic::error(
                    RulesCode::Version,
                    format!("unsupported rule file version `{}`", v.as_str()),
                )
                .expected("version: 1"),
                src,
                v.span(),
                v.as_str().len(),
            ));
        }
    }
    if let Some(n) = map.get_scalar("name") {
        if set.name.is_empty() {
            set.name = n.as_str().to_string();
        }
    }
    if let Some(hp) = map.get_node("hit_policy") {
        let s = yamlx::as_scalar(src, hp, "`hit_policy`")?;
        let p = match s.as_str() {
            "first" => HitPolicy::First,
            "unique" => HitPolicy::Unique,
            other => {
                return Err(yamlx::at(
                    Diagnostic::error(
                        RulesCode::HitPolicy,
                        format!("unknown hit policy `{other}`"),
                    )
                    .expected("`first` or `unique`")
                    .maybe_help(did_you_mean(other, ["first", "unique"])),
                    src,
                    s.span(),
                    other.len(),
                ))
            }
        };
        match policy {
            Some((prev, pf)) if *prev != p => diags.push(yamlx::at(
                Diagnostic::error(
                    RulesCode::HitPolicy,
                    "rule files disagree on the hit policy",
                )
                .expected(format!("the same hit policy as file #{}", *pf + 1)),
                src,
                s.span(),
                s.as_str().len(),
            )),
            _ => *policy = Some((p, fi)),
        }
    }
    if let Some(cnode) = map.get_node("costs") {
        let costs = Costs::load(src, cnode, diags)?;
        match set.costs {
            Some(first) if first != costs => diags.push(yamlx::at(
                Diagnostic::error(RulesCode::Duplicate, "rule files disagree on the costs")
                    .expected("one `costs:` section, or the same costs in every file"),
                src,
                cnode.span(),
                1,
            )),
            _ => set.costs = Some(costs),
        }
    }
    if let Some(fnode) = map.get_node("factors") {
        let fmap = yamlx::as_map(src, fnode, "`factors`")?;
        for (k, v) in fmap.iter() {
            match load_factor(src, fi, k, v, diags) {
                Ok(Some(f)) => {
                    if let Some(prev) = set.factors.iter().find(|p| p.name == f.name) {
                        diags.push(yamlx::at(
                            Diagnostic::error(
                                RulesCode::Duplicate,
                                format!("factor `{}` is defined twice", f.name),
                            )
                            .expected("a unique factor name")
                            .help(format!("first defined at line {}", prev.pos.line)),
                            src,
                            k.span(),
                            f.name.len(),
                        ));
                    } else {
                        set.factors.push(f);
                    }
                }
                Ok(None) => {}
                Err(d) => diags.push(d),
            }
        }
    }
    if let Some(rnode) = map.get_node("rows") {
        let rows = yamlx::as_seq(src, rnode, "`rows`")?;
        for (i, r) in rows.iter().enumerate() {
            match load_row(src, fi, i, r, set.costs.as_ref(), diags) {
                Ok(row) => {
                    if !row_ids.insert(row.id.clone()) {
                        diags.push(
                            Diagnostic::error(
                                RulesCode::Duplicate,
                                format!("row `{}` is defined twice", row.id),
                            )
                            .at_line_col(src, row.pos.line, row.pos.column, row.id.len())
                            .expected("a unique row id"),
                        );
                    }
                    set.rows.push(row);
                }
                Err(d) => diags.push(d),
            }
        }
    }
    Ok(())
}

fn load_factor(
    src: &SourceFile,
    fi: usize,
    k: &marked_yaml::types::MarkedScalarNode,
    v: &marked_yaml::Node,
    diags: &mut Vec<Diagnostic>,
) -> Result<Option<FactorDef>, Diagnostic> {
    let name = k.as_str().to_string();
    if !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
        || name.starts_with(|c: char| c.is_ascii_digit())
    {
        return Err(yamlx::at(
            Diagnostic::error(
                RulesCode::Name,
                format!("`{name}` is not a valid factor name"),
            )
            .expected("letters, digits and `_`, not starting with a digit"),
            src,
            k.span(),
            name.len(),
        ));
    }
    // `name: expr` or `name: { expr: ..., doc: ... }`
    let (expr_node, doc) = match v {
        marked_yaml::Node::Scalar(s) => (s, None),
        marked_yaml::Node::Mapping(m) => {
            yamlx::check_keys(src, m, &["expr", "doc"], "a factor", diags);
            let e = yamlx::required(src, m, "expr", &format!("factor `{name}`"))?;
            let e = yamlx::as_scalar(src, e, "`expr`")?;
            (e, m.get_scalar("doc").map(|d| d.as_str().to_string()))
        }
        other => {
            return Err(yamlx::at(
                Diagnostic::error(
                    ReadCode::Shape,
                    format!("factor `{name}` must be an expression or a mapping"),
                )
                .expected("`name: <expression>` or `name: { expr: ..., doc: ... }`"),
                src,
                other.span(),
                1,
            ))
        }
    };
    let text = expr_node.as_str();
    let offset = yamlx::scalar_text_offset(src, expr_node);
    let base = offset.unwrap_or_else(|| {
        let p = pos_of(expr_node.span(), fi);
        src.offset_of(p.line, p.column)
    });
    let expr = match offset {
        Some(_) => parse_expr(src, text, base),
        None => parse_expr(src, text, 0).map_err(|mut d| {
            // Multi-line scalar: point at its start rather than a wrong column.
            let p = pos_of(expr_node.span(), fi);
            d = d.at_line_col(src, p.line, p.column, 1);
            d
        }),
    }?;
    Ok(Some(FactorDef {
        name,
        source: expr.render(),
        expr,
        doc,
        pos: pos_of(k.span(), fi),
        expr_offset: offset,
    }))
}

fn load_row(
    src: &SourceFile,
    fi: usize,
    index: usize,
    node: &marked_yaml::Node,
    costs: Option<&Costs>,
    diags: &mut Vec<Diagnostic>,
) -> Result<RowDef, Diagnostic> {
    let m = yamlx::as_map(src, node, &format!("row #{}", index + 1))?;
    yamlx::check_keys(src, m, &["id", "when", "update", "explain"], "a row", diags);
    let id = match m.get_scalar("id") {
        Some(s) => s.as_str().to_string(),
        None => format!("row{}", index + 1),
    };
    let pos = pos_of(m.get_scalar("id").map(|s| s.span()).unwrap_or(m.span()), fi);
    let mut conds = vec![];
    if let Some(w) = m.get_node("when") {
        let wm = yamlx::as_map(src, w, "`when`")?;
        for (fk, fv) in wm.iter() {
            let s = yamlx::as_scalar(src, fv, &format!("the condition on `{}`", fk.as_str()))?;
            let cpos = pos_of(s.span(), fi);
            let spec = match parse_cond_with(s.as_str(), costs) {
                Ok(Some(spec)) => spec,
                Ok(None) => continue, // don't care
                Err(expected) => {
                    diags.push(yamlx::at(
                        Diagnostic::error(
                            RulesCode::Condition,
                            format!("cannot read condition `{}`", s.as_str()),
                        )
                        .expected(expected),
                        src,
                        s.span(),
                        s.as_str().len(),
                    ));
                    continue;
                }
            };
            let len = yamlx::scalar_text_offset(src, s)
                .map(|_| s.as_str().chars().count())
                .unwrap_or(1);
            let quoted = src.text[src.offset_of(cpos.line, cpos.column)..].starts_with(['"', '\'']);
            let cpos = if quoted {
                Pos {
                    column: cpos.column + 1,
                    ..cpos
                }
            } else {
                cpos
            };
            conds.push(RowCond {
                factor: fk.as_str().to_string(),
                spec,
                pos: cpos,
                len,
                key_pos: pos_of(fk.span(), fi),
            });
        }
    }
    let upd = yamlx::required(src, m, "update", &format!("row `{id}`"))?;
    let update = parse_update(src, upd)?;
    let explain = m
        .get_scalar("explain")
        .map(|s| s.as_str().to_string())
        .unwrap_or_default();
    Ok(RowDef {
        id,
        conds,
        update,
        explain,
        pos,
    })
}

/// `true`, `false`, `-`/`any` (don't care), or a threshold such as `< 0.35`, `>= 1.5m`.
pub fn parse_cond(s: &str) -> Result<Option<CondSpec>, String> {
    parse_cond_with(s, None)
}

/// As [`parse_cond`], and a threshold may also be one the costs set
/// (`>= promote`; [`THRESHOLDS`]).
pub fn parse_cond_with(s: &str, costs: Option<&Costs>) -> Result<Option<CondSpec>, String> {
    let t = s.trim();
    match t {
        "true" | "yes" => return Ok(Some(CondSpec::Is(true))),
        "false" | "no" => return Ok(Some(CondSpec::Is(false))),
        "-" | "any" | "" => return Ok(None),
        _ => {}
    }
    let expected = || {
        "`true`, `false`, `-` (don't care) or a threshold such as `< 0.35` or `>= 1.5m`".to_string()
    };
    let op_len =
        if t.starts_with("<=") || t.starts_with(">=") || t.starts_with("==") || t.starts_with("!=")
        {
            2
        } else if t.starts_with('<') || t.starts_with('>') {
            1
        } else {
            return Err(expected());
        };
    let op = CmpOp::parse(&t[..op_len]).ok_or_else(expected)?;
    let rest = t[op_len..].trim();
    if rest.starts_with(|c: char| c.is_ascii_alphabetic()) {
        let v = super::costs::resolve(rest, costs)?;
        return Ok(Some(CondSpec::Cmp(op, v, None)));
    }
    let (num, unit) = if let Some(n) = rest.strip_suffix("deg") {
        (n, Some(Unit::Degree))
    } else if let Some(n) = rest.strip_suffix("cm") {
        (n, Some(Unit::Metre))
    } else if let Some(n) = rest.strip_suffix('m') {
        (n, Some(Unit::Metre))
    } else {
        (rest, None)
    };
    let mut v: f64 = num.trim().parse().map_err(|_| expected())?;
    if !v.is_finite() {
        return Err(expected());
    }
    if rest.ends_with("cm") {
        v /= 100.0;
    }
    Ok(Some(CondSpec::Cmp(op, v, unit)))
}

fn parse_update(src: &SourceFile, n: &marked_yaml::Node) -> Result<UpdateSpec, Diagnostic> {
    let bad = |span: &marked_yaml::Span, what: &str, len: usize, help: Option<String>| {
        yamlx::at(
            Diagnostic::error(RulesCode::Update, format!("unknown update `{what}`"))
                .expected("continue, refine, transfer, complete, {promote: next|supported|furthest_supported} or {repair: suffix|suffix_from_previous|global}")
                .maybe_help(help),
            src,
            span,
            len,
        )
    };
    match n {
        marked_yaml::Node::Scalar(s) => match s.as_str() {
            "continue" => Ok(UpdateSpec::Continue),
            "refine" => Ok(UpdateSpec::Refine),
            "transfer" => Ok(UpdateSpec::Transfer),
            "complete" => Ok(UpdateSpec::Complete),
            "promote" => Ok(UpdateSpec::Promote {
                target: PromoteTarget::Next,
            }),
            "repair" => Ok(UpdateSpec::Repair {
                scope: RepairScope::Suffix,
                start: RepairStart::Active,
            }),
            other => Err(bad(
                s.span(),
                other,
                other.len(),
                did_you_mean(other, UPDATE_KINDS),
            )),
        },
        marked_yaml::Node::Mapping(m) if m.len() == 1 => {
            let (k, v) = m.iter().next().expect("one entry");
            let arg = yamlx::as_scalar(src, v, "the update's parameter")?;
            match (k.as_str(), arg.as_str()) {
                ("promote", "next") => Ok(UpdateSpec::Promote {
                    target: PromoteTarget::Next,
                }),
                ("promote", "supported") => Ok(UpdateSpec::Promote {
                    target: PromoteTarget::Supported,
                }),
                ("promote", "furthest_supported") => Ok(UpdateSpec::Promote {
                    target: PromoteTarget::FurthestSupported,
                }),
                ("repair", "suffix") => Ok(UpdateSpec::Repair {
                    scope: RepairScope::Suffix,
                    start: RepairStart::Active,
                }),
                ("repair", "suffix_from_previous") => Ok(UpdateSpec::Repair {
                    scope: RepairScope::Suffix,
                    start: RepairStart::Previous,
                }),
                ("repair", "global") => Ok(UpdateSpec::Repair {
                    scope: RepairScope::Global,
                    start: RepairStart::Active,
                }),
                ("promote", other) => Err(yamlx::at(
                    Diagnostic::error(
                        RulesCode::Update,
                        format!("unknown promote target `{other}`"),
                    )
                    .expected("next, supported or furthest_supported")
                    .maybe_help(did_you_mean(
                        other,
                        ["next", "supported", "furthest_supported"],
                    )),
                    src,
                    arg.span(),
                    other.len(),
                )),
                ("repair", other) => Err(yamlx::at(
                    Diagnostic::error(RulesCode::Update, format!("unknown repair scope `{other}`"))
                        .expected("suffix, suffix_from_previous or global")
                        .maybe_help(did_you_mean(
                            other,
                            ["suffix", "suffix_from_previous", "global"],
                        )),
                    src,
                    arg.span(),
                    other.len(),
                )),
                (kind, _) => Err(bad(
                    k.span(),
                    kind,
                    kind.len(),
                    did_you_mean(kind, ["promote", "repair"]),
                )),
            }
        }
        other => Err(bad(other.span(), yamlx::node_kind(other), 1, None)),
    }
}
