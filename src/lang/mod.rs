//! The DSL: syntax (pest), the evidence schema, type checking and the
//! compiled expression form evaluated per evidence packet.

//!
//! The modules are the crate's own: what embedders use is re-exported here.

pub(crate) mod ast;
pub(crate) mod bindings;
pub(crate) mod check;
pub(crate) mod eval;
pub(crate) mod parse;
pub(crate) mod schema;

pub use ast::{quote, CmpOp, Expr, ExprKind, Name, Span, Unit};
pub use bindings::{AnchorSlots, Bindings, EnumSlot, EXECUTOR_STATES, RECOVERY_STATES};
pub use check::FUNCTIONS;
pub use eval::{AnchorEntry, Context, CtxVar, Evidence, Val};
pub use parse::parse_expr;
pub use schema::{
    EnumDecl, ExecutorDecl, ExecutorRole, FieldDecl, FieldKind, FieldNode, FieldTree, RecordDecl,
    Schema, Slot, Type, DEFAULT_RELIABILITY, PACKET_TAGS,
};
