//! Untyped syntax trees of the DSL, with byte spans into their source file.

use serde::Serialize;

/// Byte range in a source file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
pub struct Span {
    pub start: usize,
    pub end: usize,
}

impl Span {
    pub fn new(start: usize, end: usize) -> Self {
        Span { start, end }
    }
    pub fn len(&self) -> usize {
        self.end.saturating_sub(self.start)
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
pub enum Unit {
    /// Metres (lengths are stored in metres).
    Metre,
    /// Degrees (angles are stored in degrees).
    Degree,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
pub enum CmpOp {
    Eq,
    Ne,
    Lt,
    Le,
    Gt,
    Ge,
}

impl CmpOp {
    pub fn symbol(self) -> &'static str {
        match self {
            CmpOp::Eq => "==",
            CmpOp::Ne => "!=",
            CmpOp::Lt => "<",
            CmpOp::Le => "<=",
            CmpOp::Gt => ">",
            CmpOp::Ge => ">=",
        }
    }

    pub fn parse(s: &str) -> Option<CmpOp> {
        Some(match s {
            "==" => CmpOp::Eq,
            "!=" => CmpOp::Ne,
            "<" => CmpOp::Lt,
            "<=" => CmpOp::Le,
            ">" => CmpOp::Gt,
            ">=" => CmpOp::Ge,
            _ => return None,
        })
    }

    pub fn holds(self, a: f64, b: f64) -> bool {
        match self {
            CmpOp::Eq => a == b,
            CmpOp::Ne => a != b,
            CmpOp::Lt => a < b,
            CmpOp::Le => a <= b,
            CmpOp::Gt => a > b,
            CmpOp::Ge => a >= b,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Expr {
    pub kind: ExprKind,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum ExprKind {
    Bool(bool),
    Number(f64),
    Quantity(f64, Unit),
    Str(String),
    /// `a`, `a.b`, `executor.status`; a lone identifier may also be a label
    /// or enum variant, decided by the type checker from context.
    Path(Vec<String>),
    Call(String, Span, Vec<Expr>),
    Not(Box<Expr>),
    And(Vec<Expr>),
    Or(Vec<Expr>),
    Cmp(CmpOp, Box<Expr>, Box<Expr>),
}

impl Expr {
    /// Source-like rendering, used in tables and traces.
    pub fn render(&self) -> String {
        match &self.kind {
            ExprKind::Bool(b) => b.to_string(),
            ExprKind::Number(n) => fmt_num(*n),
            ExprKind::Quantity(n, Unit::Metre) => format!("{}m", fmt_num(*n)),
            ExprKind::Quantity(n, Unit::Degree) => format!("{}deg", fmt_num(*n)),
            ExprKind::Str(s) => format!("{s:?}"),
            ExprKind::Path(p) => p.join("."),
            ExprKind::Call(f, _, args) => {
                let a: Vec<String> = args.iter().map(Expr::render).collect();
                format!("{f}({})", a.join(", "))
            }
            ExprKind::Not(e) => format!("not {}", e.render_atom()),
            ExprKind::And(es) => es
                .iter()
                .map(Expr::render_atom)
                .collect::<Vec<_>>()
                .join(" and "),
            ExprKind::Or(es) => es
                .iter()
                .map(Expr::render_atom)
                .collect::<Vec<_>>()
                .join(" or "),
            ExprKind::Cmp(op, a, b) => format!("{} {} {}", a.render(), op.symbol(), b.render()),
        }
    }

    fn render_atom(&self) -> String {
        match &self.kind {
            ExprKind::And(_) | ExprKind::Or(_) => format!("({})", self.render()),
            _ => self.render(),
        }
    }

    /// Every identifier this expression reads (paths and label arguments),
    /// used to record which evidence field a refinement sharpens.
    pub fn mentions(&self, out: &mut Vec<String>) {
        match &self.kind {
            ExprKind::Path(p) => out.push(p.join(".")),
            ExprKind::Call(f, _, args) => {
                let inner: Vec<String> = args.iter().map(Expr::render).collect();
                out.push(format!("{f}({})", inner.join(", ")));
            }
            ExprKind::Not(e) => e.mentions(out),
            ExprKind::And(es) | ExprKind::Or(es) => es.iter().for_each(|e| e.mentions(out)),
            ExprKind::Cmp(_, a, b) => {
                a.mentions(out);
                if !matches!(b.kind, ExprKind::Path(_)) {
                    b.mentions(out);
                }
            }
            _ => {}
        }
    }
}

/// A DSL string literal for `s` (the inverse of the parser's unquoting).
pub fn quote(s: &str) -> String {
    let mut out = String::from("\"");
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\t' => out.push_str("\\t"),
            '\r' => out.push_str("\\r"),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

pub fn fmt_num(n: f64) -> String {
    if n.fract() == 0.0 && n.abs() < 1e15 {
        format!("{}", n as i64)
    } else {
        let s = format!("{n:.4}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

/// A name with the span it was written at.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Name {
    pub text: String,
    pub span: Span,
}

// ---------------------------------------------------------------- schema AST

#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum TypeExpr {
    Named(Name),
    Set(Name),
    Map(Name, Name),
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FieldAst {
    pub name: Name,
    pub ty: TypeExpr,
    pub ty_span: Span,
    pub tag: Option<Name>,
    pub doc: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SchemaAst {
    pub name: Name,
    pub version: u32,
    pub enums: Vec<(Name, Vec<Name>)>,
    pub records: Vec<(Name, Vec<FieldAst>)>,
    pub executors: Vec<(Name, Option<String>)>,
    pub packet: Vec<FieldAst>,
    pub memory: Vec<FieldAst>,
    /// Where the first `packet` / `memory` block's keyword is.
    pub packet_at: Option<Span>,
    pub memory_at: Option<Span>,
}

// ---------------------------------------------------------------- workflow AST

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StageAst {
    pub id: Name,
    pub span: Span,
    pub terminal: bool,
    pub goal: Option<String>,
    pub action: Option<Name>,
    pub target: Option<Name>,
    pub instruction_span: Option<(usize, usize, Span)>,
    pub expected: Option<Expr>,
    pub handoff: Option<Expr>,
    pub refine: Option<Expr>,
    pub carriers: Vec<Name>,
    pub status: Option<Name>,
    /// Clauses given twice, reported by the checker.
    pub duplicates: Vec<Name>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WorkflowAst {
    pub name: Name,
    pub instruction: Option<String>,
    pub stages: Vec<StageAst>,
}
