//! pest front end: source text → untyped AST, with errors as [`Diagnostic`]s.

use super::ast::*;
use crate::diag::{Diagnostic, ParseCode, SourceFile};
use pest::iterators::Pair;
use pest::Parser;

/// The parser pest derives from the grammar, and its generated `Rule`
/// enum, kept out of the crate's face.
mod grammar {
    #[derive(pest_derive::Parser)]
    #[grammar = "../grammar/contextflow.pest"]
    pub(super) struct DslParser;
}
use grammar::{DslParser, Rule};

/// Friendly names for grammar rules, used in "expected ..." messages.
fn rule_name(r: Rule) -> &'static str {
    match r {
        Rule::ident => "an identifier",
        Rule::string => "a quoted string",
        Rule::number => "a number",
        Rule::integer => "an integer",
        Rule::expr | Rule::or_expr | Rule::and_expr | Rule::not_expr | Rule::cmp_expr => {
            "an expression"
        }
        Rule::atom | Rule::call | Rule::literal | Rule::path | Rule::quantity => "a value",
        Rule::cmp_op => "a comparison (==, !=, <, <=, >, >=)",
        Rule::kw_and => "`and`",
        Rule::kw_or => "`or`",
        Rule::kw_not => "`not`",
        Rule::unit => "a unit (m, cm, deg)",
        Rule::EOI => "end of input",
        Rule::type_expr | Rule::map_type | Rule::set_type => "a type",
        Rule::field => "a field `name: type`",
        Rule::field_tag => "a tag such as `@a`",
        Rule::field_doc => "a doc string",
        Rule::enum_decl => "`enum`",
        Rule::record_decl => "`record`",
        Rule::executors_decl => "`executors`",
        Rule::section_decl => "`packet` or `memory`",
        Rule::executor => "an executor name",
        Rule::executor_role => "`: ROLE` (route, search or approach)",
        Rule::executor_reliability => "`reliability P` (a probability in [0.5, 1))",
        Rule::stage => "`stage` or `terminal stage`",
        Rule::kw_terminal => "`terminal`",
        Rule::instruction => "`instruction \"...\"`",
        Rule::workflow => "`workflow NAME {`",
        Rule::span_range => "a range `START..END`",
        Rule::ident_list => "a comma-separated list of names",
        Rule::clause_goal => "`goal`",
        Rule::clause_action => "`action`",
        Rule::clause_target => "`target`",
        Rule::clause_span => "`span`",
        Rule::clause_expected => "`expected`",
        Rule::clause_handoff => "`handoff`",
        Rule::clause_refine => "`refine`",
        Rule::clause_carriers => "`carriers`",
        Rule::clause_status => "`status`",
        _ => "valid syntax",
    }
}

fn pest_error(src: &SourceFile, base: usize, e: pest::error::Error<Rule>) -> Diagnostic {
    use pest::error::{ErrorVariant, InputLocation};
    let pos = match e.location {
        InputLocation::Pos(p) => p,
        InputLocation::Span((s, _)) => s,
    };
    let (msg, expected) = match &e.variant {
        ErrorVariant::ParsingError { positives, .. } => {
            let mut names: Vec<&str> = positives.iter().map(|r| rule_name(*r)).collect();
            names.sort();
            names.dedup();
            let found = src.text[(base + pos).min(src.text.len())..]
                .chars()
                .take_while(|c| !c.is_whitespace())
                .take(16)
                .collect::<String>();
            let found = if found.is_empty() {
                "end of input".to_string()
            } else {
                format!("`{found}`")
            };
            let exp = match names.len() {
                0 => "valid syntax".to_string(),
                1 => names[0].to_string(),
                _ => {
                    let last = names.pop().unwrap_or_default();
                    format!("{} or {}", names.join(", "), last)
                }
            };
            (format!("syntax error: unexpected {found}"), exp)
        }
        ErrorVariant::CustomError { message } if message.contains("stack limit") => (
            "the expression nests too deeply".to_string(),
            "fewer nested parentheses or calls".to_string(),
        ),
        ErrorVariant::CustomError { message } => (message.clone(), "valid syntax".to_string()),
    };
    Diagnostic::error(ParseCode::Syntax, msg)
        .at(src, base + pos, 1)
        .expected(expected)
}

fn span_of(p: &Pair<Rule>, base: usize) -> Span {
    let s = p.as_span();
    Span::new(s.start() + base, s.end() + base)
}

fn name_of(p: &Pair<Rule>, base: usize) -> Name {
    Name {
        text: p.as_str().to_string(),
        span: span_of(p, base),
    }
}

fn unquote(s: &str) -> String {
    let inner = &s[1..s.len() - 1];
    let mut out = String::with_capacity(inner.len());
    let mut chars = inner.chars();
    while let Some(c) = chars.next() {
        if c == '\\' {
            match chars.next() {
                Some('n') => out.push('\n'),
                Some('t') => out.push('\t'),
                Some('r') => out.push('\r'),
                Some(o) => out.push(o),
                None => {}
            }
        } else {
            out.push(c);
        }
    }
    out
}

/// Parses one expression. `text` is the expression itself; `base` is its byte
/// offset inside `src` so spans point into the real file (e.g. a YAML value).
pub fn parse_expr(src: &SourceFile, text: &str, base: usize) -> Result<Expr, Diagnostic> {
    // pest reports positions relative to `text`; errors quote `src` via `base`.
    let mut pairs =
        DslParser::parse(Rule::expression_file, text).map_err(|e| pest_error(src, base, e))?;
    let file = pairs.next().expect("expression_file matched");
    let expr = file
        .into_inner()
        .next()
        .expect("expr inside expression_file");
    Ok(build_expr(expr, base))
}

fn build_expr(p: Pair<Rule>, base: usize) -> Expr {
    let span = span_of(&p, base);
    match p.as_rule() {
        Rule::expr | Rule::atom => {
            let inner = p.into_inner().next().expect("non-empty");
            let mut e = build_expr(inner, base);
            if e.span.is_empty() {
                e.span = span;
            }
            e
        }
        Rule::or_expr | Rule::and_expr => {
            let is_or = p.as_rule() == Rule::or_expr;
            let mut parts: Vec<Expr> = p
                .into_inner()
                .filter(|q| !matches!(q.as_rule(), Rule::kw_and | Rule::kw_or))
                .map(|q| build_expr(q, base))
                .collect();
            if parts.len() == 1 {
                parts.pop().expect("one part")
            } else if is_or {
                Expr {
                    kind: ExprKind::Or(parts),
                    span,
                }
            } else {
                Expr {
                    kind: ExprKind::And(parts),
                    span,
                }
            }
        }
        Rule::not_expr => {
            let mut inner = p.into_inner();
            let first = inner.next().expect("non-empty");
            if first.as_rule() == Rule::kw_not {
                let e = build_expr(inner.next().expect("operand of not"), base);
                Expr {
                    kind: ExprKind::Not(Box::new(e)),
                    span,
                }
            } else {
                build_expr(first, base)
            }
        }
        Rule::cmp_expr => {
            let mut inner = p.into_inner();
            let lhs = build_expr(inner.next().expect("lhs"), base);
            match inner.next() {
                None => lhs,
                Some(op) => {
                    let op = CmpOp::parse(op.as_str()).expect("grammar only admits known ops");
                    let rhs = build_expr(inner.next().expect("rhs"), base);
                    Expr {
                        kind: ExprKind::Cmp(op, Box::new(lhs), Box::new(rhs)),
                        span,
                    }
                }
            }
        }
        Rule::call => {
            let mut inner = p.into_inner();
            let f = inner.next().expect("function name");
            let fspan = span_of(&f, base);
            let args = inner.map(|a| build_expr(a, base)).collect();
            Expr {
                kind: ExprKind::Call(f.as_str().to_string(), fspan, args),
                span,
            }
        }
        Rule::literal => {
            let inner = p.into_inner().next().expect("literal body");
            match inner.as_rule() {
                Rule::kw_true => Expr {
                    kind: ExprKind::Bool(true),
                    span,
                },
                Rule::kw_false => Expr {
                    kind: ExprKind::Bool(false),
                    span,
                },
                Rule::string => Expr {
                    kind: ExprKind::Str(unquote(inner.as_str())),
                    span,
                },
                Rule::quantity => {
                    let mut q = inner.into_inner();
                    let n: f64 = q
                        .next()
                        .expect("number")
                        .as_str()
                        .parse()
                        .unwrap_or(f64::NAN);
                    match q.next().map(|u| u.as_str()) {
                        None => Expr {
                            kind: ExprKind::Number(n),
                            span,
                        },
                        Some("m") => Expr {
                            kind: ExprKind::Quantity(n, Unit::Metre),
                            span,
                        },
                        Some("cm") => Expr {
                            kind: ExprKind::Quantity(n / 100.0, Unit::Metre),
                            span,
                        },
                        Some(_) => Expr {
                            kind: ExprKind::Quantity(n, Unit::Degree),
                            span,
                        },
                    }
                }
                _ => unreachable!("literal alternatives are fixed by the grammar"),
            }
        }
        Rule::path => {
            let parts = p.into_inner().map(|q| q.as_str().to_string()).collect();
            Expr {
                kind: ExprKind::Path(parts),
                span,
            }
        }
        r => unreachable!("unexpected rule {r:?} in expression"),
    }
}

// ---------------------------------------------------------------- schema

/// Parses an evidence schema file into its syntax tree.
pub fn parse_schema(src: &SourceFile) -> Result<SchemaAst, Diagnostic> {
    let mut pairs =
        DslParser::parse(Rule::schema_file, &src.text).map_err(|e| pest_error(src, 0, e))?;
    let file = pairs.next().expect("schema_file");
    let mut inner = file.into_inner();
    let name = name_of(&inner.next().expect("schema name"), 0);
    let version_pair = inner.next().expect("version");
    let version = version_pair.as_str().parse::<u32>().map_err(|_| {
        Diagnostic::error(ParseCode::Syntax, "schema version is too large")
            .at(
                src,
                version_pair.as_span().start(),
                version_pair.as_str().len(),
            )
            .expected("a small integer")
    })?;
    let mut ast = SchemaAst {
        name,
        version,
        enums: vec![],
        records: vec![],
        executors: vec![],
        packet: vec![],
        memory: vec![],
        packet_at: None,
        memory_at: None,
    };
    for item in inner {
        match item.as_rule() {
            Rule::enum_decl => {
                let mut it = item.into_inner();
                let n = name_of(&it.next().expect("enum name"), 0);
                ast.enums.push((n, it.map(|v| name_of(&v, 0)).collect()));
            }
            Rule::record_decl => {
                let mut it = item.into_inner();
                let n = name_of(&it.next().expect("record name"), 0);
                ast.records.push((n, it.map(build_field).collect()));
            }
            Rule::executors_decl => {
                for ex in item.into_inner() {
                    let mut it = ex.into_inner();
                    let name = name_of(&it.next().expect("executor name"), 0);
                    let mut role = None;
                    let mut reliability = None;
                    let mut doc = None;
                    for p in it {
                        match p.as_rule() {
                            Rule::executor_role => {
                                role = Some(name_of(&p.into_inner().next().expect("role"), 0));
                            }
                            Rule::executor_reliability => {
                                let n = p.into_inner().next().expect("reliability");
                                reliability = Some(name_of(&n, 0));
                            }
                            _ => doc = Some(unquote(p.as_str())),
                        }
                    }
                    ast.executors.push(ExecutorAst {
                        name,
                        role,
                        reliability,
                        doc,
                    });
                }
            }
            Rule::section_decl => {
                let is_memory = item.as_str().starts_with("memory");
                let start = item.as_span().start();
                // `packet` and `memory` are both six letters long.
                let keyword = Span::new(start, start + 6);
                let fields: Vec<FieldAst> = item.into_inner().map(build_field).collect();
                if is_memory {
                    ast.memory.extend(fields);
                    ast.memory_at.get_or_insert(keyword);
                } else {
                    ast.packet.extend(fields);
                    ast.packet_at.get_or_insert(keyword);
                }
            }
            Rule::EOI => {}
            r => unreachable!("unexpected rule {r:?} in schema"),
        }
    }
    Ok(ast)
}

fn build_field(p: Pair<Rule>) -> FieldAst {
    let mut it = p.into_inner();
    let name = name_of(&it.next().expect("field name"), 0);
    let ty_pair = it.next().expect("field type");
    let ty_span = span_of(&ty_pair, 0);
    let t = ty_pair.into_inner().next().expect("type body");
    let ty = match t.as_rule() {
        Rule::ident => TypeExpr::Named(name_of(&t, 0)),
        Rule::set_type => TypeExpr::Set(name_of(&t.into_inner().next().expect("elem"), 0)),
        Rule::map_type => {
            let mut kv = t.into_inner();
            let k = name_of(&kv.next().expect("key"), 0);
            let v = name_of(&kv.next().expect("value"), 0);
            TypeExpr::Map(k, v)
        }
        r => unreachable!("unexpected rule {r:?} in type"),
    };
    let mut tag = None;
    let mut doc = None;
    for rest in it {
        match rest.as_rule() {
            Rule::field_tag => {
                tag = Some(name_of(&rest.into_inner().next().expect("tag ident"), 0));
            }
            Rule::field_doc => doc = Some(unquote(rest.as_str())),
            r => unreachable!("unexpected rule {r:?} in field"),
        }
    }
    FieldAst {
        name,
        ty,
        ty_span,
        tag,
        doc,
    }
}

// ---------------------------------------------------------------- workflow

/// Parses a contract file into its syntax tree.
pub fn parse_workflow(src: &SourceFile) -> Result<WorkflowAst, Diagnostic> {
    let mut pairs =
        DslParser::parse(Rule::workflow_file, &src.text).map_err(|e| pest_error(src, 0, e))?;
    let file = pairs.next().expect("workflow_file");
    let wf = file.into_inner().next().expect("workflow");
    let mut it = wf.into_inner();
    let name = name_of(&it.next().expect("workflow name"), 0);
    let mut ast = WorkflowAst {
        name,
        instruction: None,
        stages: vec![],
    };
    for item in it {
        match item.as_rule() {
            Rule::instruction => {
                let s = item.into_inner().next().expect("instruction string");
                ast.instruction = Some(unquote(s.as_str()));
            }
            Rule::stage => ast.stages.push(build_stage(src, item)?),
            r => unreachable!("unexpected rule {r:?} in workflow"),
        }
    }
    Ok(ast)
}

fn build_stage(src: &SourceFile, p: Pair<Rule>) -> Result<StageAst, Diagnostic> {
    let span = span_of(&p, 0);
    let mut it = p.into_inner().peekable();
    let terminal = it
        .peek()
        .map(|q| q.as_rule() == Rule::kw_terminal)
        .unwrap_or(false);
    if terminal {
        it.next();
    }
    let id = name_of(&it.next().expect("stage id"), 0);
    let mut st = StageAst {
        id,
        span,
        terminal,
        goal: None,
        action: None,
        target: None,
        instruction_span: None,
        expected: None,
        handoff: None,
        refine: None,
        carriers: vec![],
        status: None,
        duplicates: vec![],
    };
    for clause in it {
        let rule = clause.as_rule();
        let keyword = Name {
            text: clause
                .as_str()
                .split_whitespace()
                .next()
                .unwrap_or("")
                .to_string(),
            span: Span::new(clause.as_span().start(), clause.as_span().start() + 1),
        };
        let body = clause.into_inner().next().expect("clause body");
        let seen_before = match rule {
            Rule::clause_goal => st.goal.replace(unquote(body.as_str())).is_some(),
            Rule::clause_action => st.action.replace(name_of(&body, 0)).is_some(),
            Rule::clause_target => st.target.replace(name_of(&body, 0)).is_some(),
            Rule::clause_span => {
                let sp = span_of(&body, 0);
                let mut nums = body.into_inner();
                let a = nums.next().expect("start").as_str();
                let b = nums.next().expect("end").as_str();
                let (a, b) = match (a.parse::<usize>(), b.parse::<usize>()) {
                    (Ok(a), Ok(b)) => (a, b),
                    _ => {
                        return Err(
                            Diagnostic::error(ParseCode::Syntax, "span bound is too large")
                                .at(src, sp.start, sp.len())
                                .expected("byte offsets into the instruction"),
                        )
                    }
                };
                st.instruction_span.replace((a, b, sp)).is_some()
            }
            Rule::clause_expected => st.expected.replace(build_expr(body, 0)).is_some(),
            Rule::clause_handoff => st.handoff.replace(build_expr(body, 0)).is_some(),
            Rule::clause_refine => st.refine.replace(build_expr(body, 0)).is_some(),
            Rule::clause_carriers => {
                let had = !st.carriers.is_empty();
                st.carriers = body.into_inner().map(|n| name_of(&n, 0)).collect();
                had
            }
            Rule::clause_status => st.status.replace(name_of(&body, 0)).is_some(),
            r => unreachable!("unexpected rule {r:?} in stage"),
        };
        if seen_before {
            st.duplicates.push(keyword);
        }
    }
    Ok(st)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn e(s: &str) -> Expr {
        parse_expr(&SourceFile::new("t", s), s, 0).unwrap()
    }

    #[test]
    fn precedence_and_units() {
        assert_eq!(
            e("seen(sink) and confidence(sink) >= 0.6 or not near(double_doors, 150cm)").render(),
            "(seen(sink) and confidence(sink) >= 0.6) or not near(double_doors, 1.5m)"
        );
        assert_eq!(e("region == hallway").render(), "region == hallway");
        assert_eq!(e("bearing(sink) < 30deg").render(), "bearing(sink) < 30deg");
    }

    #[test]
    fn keywords_need_word_boundaries() {
        assert_eq!(e("android").render(), "android");
        assert_eq!(e("notable").render(), "notable");
        assert_eq!(e("not notable").render(), "not notable");
    }

    #[test]
    fn errors_point_at_the_problem() {
        let src = SourceFile::new("x.cf", "seen(sink) and");
        let d = parse_expr(&src, &src.text, 0).unwrap_err();
        let loc = d.location.unwrap();
        assert_eq!((loc.line, loc.column), (1, 15));
        assert_eq!(d.expected.as_deref(), Some("an expression"));
    }
}
