//! The DSL: syntax (pest), the evidence schema, type checking and the
//! compiled expression form evaluated per evidence packet.

pub mod ast;
pub mod bindings;
pub mod check;
pub mod eval;
pub mod parse;
pub mod schema;
