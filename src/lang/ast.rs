//! Untyped syntax trees of the DSL, with byte spans into their source file.

use serde::Serialize;

/// Byte range in a source file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
pub struct Span {
    /// First byte.
    pub start: usize,
    /// One past the last byte.
    pub end: usize,
}

impl Span {
    /// The bytes `start..end`.
    pub fn new(start: usize, end: usize) -> Self {
        Span { start, end }
    }
    /// Its length in bytes.
    pub fn len(&self) -> usize {
        self.end.saturating_sub(self.start)
    }
    /// Whether it covers nothing.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The unit a quantity literal is written in (`1.5m`, `30deg`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
pub enum Unit {
    /// Metres (lengths are stored in metres).
    Metre,
    /// Degrees (angles are stored in degrees).
    Degree,
}

/// A comparison operator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
pub enum CmpOp {
    /// `==`
    Eq,
    /// `!=`
    Ne,
    /// `<`
    Lt,
    /// `<=`
    Le,
    /// `>`
    Gt,
    /// `>=`
    Ge,
}

impl CmpOp {
    /// The operator as written.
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

    /// The operator `s` spells, if any.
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

    /// `a op b` on numbers (false when either is NaN, except `!=`).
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

/// An expression of the DSL (conditions, factors), where it was written.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Expr {
    /// What it is.
    pub kind: ExprKind,
    /// Where it is in its source.
    pub span: Span,
}

/// The forms of an expression.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum ExprKind {
    /// `true` / `false`.
    Bool(bool),
    /// A plain number.
    Number(f64),
    /// A number with a unit, stored in metres or degrees.
    Quantity(f64, Unit),
    /// A string literal.
    Str(String),
    /// `a`, `a.b`, `executor.status`; a lone identifier may also be a label
    /// or enum variant, decided by the type checker from context.
    Path(Vec<String>),
    /// A built-in function, `near(sink, 1.5m)`: its name, the name's span,
    /// the arguments.
    Call(String, Span, Vec<Expr>),
    /// `not e`.
    Not(Box<Expr>),
    /// `a and b and …`, flattened.
    And(Vec<Expr>),
    /// `a or b or …`, flattened.
    Or(Vec<Expr>),
    /// `a op b`.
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

/// A number as the DSL writes it: integers without a point, others with
/// at most four decimals and no trailing zeros.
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
    /// The name.
    pub text: String,
    /// Where it was written.
    pub span: Span,
}

// ---------------------------------------------------------------- schema AST

/// A field's type as written in the schema, names unresolved.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum TypeExpr {
    /// `bool`, `prob`, an enum or a record.
    Named(Name),
    /// `set<T>`.
    Set(Name),
    /// `map<K, V>`.
    Map(Name, Name),
}

/// A field of a record, the packet or the memory, as written.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FieldAst {
    /// The field's name.
    pub name: Name,
    /// Its type.
    pub ty: TypeExpr,
    /// Where the type is written.
    pub ty_span: Span,
    /// The packet component it belongs to (`@p`: [`super::schema::PACKET_TAGS`]).
    pub tag: Option<Name>,
    /// Its doc string.
    pub doc: Option<String>,
}

/// An evidence schema file (`.cfs`), parsed, not yet checked.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SchemaAst {
    /// The name after `schema`.
    pub name: Name,
    /// Its `version`.
    pub version: u32,
    /// Enums and their variants.
    pub enums: Vec<(Name, Vec<Name>)>,
    /// Records and their fields.
    pub records: Vec<(Name, Vec<FieldAst>)>,
    /// The `executors { … }` block: names, roles and doc strings.
    pub executors: Vec<ExecutorAst>,
    /// The evidence packet's fields.
    pub packet: Vec<FieldAst>,
    /// The memory's fields.
    pub memory: Vec<FieldAst>,
    /// Where the first `packet` / `memory` block's keyword is.
    pub packet_at: Option<Span>,
    /// See `packet_at`.
    pub memory_at: Option<Span>,
}

// ---------------------------------------------------------------- workflow AST

/// A stage of a contract file, parsed, not yet checked.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StageAst {
    /// Its id.
    pub id: Name,
    /// The whole stage block.
    pub span: Span,
    /// Declared `terminal stage`.
    pub terminal: bool,
    /// Its `goal` string.
    pub goal: Option<String>,
    /// Its `action`.
    pub action: Option<Name>,
    /// Its `target` label.
    pub target: Option<Name>,
    /// Its `span a..b` (bytes of the instruction) and where that is written.
    pub instruction_span: Option<(usize, usize, Span)>,
    /// Its `expected` condition.
    pub expected: Option<Expr>,
    /// Its `handoff` condition.
    pub handoff: Option<Expr>,
    /// Its `refine` condition.
    pub refine: Option<Expr>,
    /// Its `carriers`, in order.
    pub carriers: Vec<Name>,
    /// Its `status`.
    pub status: Option<Name>,
    /// Clauses given twice, reported by the checker.
    pub duplicates: Vec<Name>,
}

/// A contract file, parsed, not yet checked.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WorkflowAst {
    /// The name after `workflow`.
    pub name: Name,
    /// Its `instruction` string.
    pub instruction: Option<String>,
    /// Its stages, in order.
    pub stages: Vec<StageAst>,
}

/// One executor of the `executors { … }` block as written:
/// `route_nav: route reliability 0.7 "doc"`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ExecutorAst {
    /// Its name.
    pub name: Name,
    /// The role after the colon, if one is written.
    pub role: Option<Name>,
    /// The reliability after `reliability`, as written (checked later).
    pub reliability: Option<Name>,
    /// Its doc string.
    pub doc: Option<String>,
}
