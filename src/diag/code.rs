//! Typed diagnostic codes, one enum per phase of the pipeline.
//!
//! Which phase found a problem says where to look for the fix: reading the
//! file at all ([`ReadCode`]), its syntax ([`ParseCode`]), the schema,
//! ontology, contracts and expressions ([`CheckCode`]), the rule files and
//! their table ([`RulesCode`]), an evidence packet ([`EvidenceCode`]), an
//! instruction turned into contracts ([`InstantiateCode`]), or a run of the
//! engine and the tools built on it ([`RunCode`]). cedar-policy
//! keeps its parse, validation and evaluation errors apart the same way.
//!
//! Each code renders as a stable kebab-case name (`error[unknown-label]`, the
//! `code` field of `--json`), which is what scripts match on. Two phases may
//! share a name (a duplicate stage and a duplicate rule row are both
//! `duplicate`); the phase is in [`Code::phase`].

use serde::{Serialize, Serializer};
use std::fmt;

/// Declares a phase's code enum: each variant with its doc and the
/// kebab-case name it renders as.
macro_rules! codes {
    (
        $(#[$meta:meta])*
        $name:ident as $wrap:ident {
            $( $(#[$vmeta:meta])* $variant:ident => $text:literal, )+
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub enum $name {
            $( $(#[$vmeta])* $variant, )+
        }

        impl $name {
            /// Every code of this phase, in declaration order.
            pub const ALL: &'static [$name] = &[$($name::$variant),+];

            /// The stable kebab-case name the code renders as.
            pub const fn as_str(self) -> &'static str {
                match self {
                    $( $name::$variant => $text, )+
                }
            }
        }

        impl From<$name> for Code {
            fn from(c: $name) -> Code {
                Code::$wrap(c)
            }
        }

        impl fmt::Display for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(self.as_str())
            }
        }
    };
}

codes! {
    /// Reading an input before its language is known: the file, its size,
    /// its encoding, its JSON or YAML, and the shape a reader expects.
    ReadCode as Read {
        /// The file could not be read or written.
        Io => "io",
        /// The input is over the size limit of its reader.
        TooLarge => "too-large",
        /// The input is not UTF-8.
        Encoding => "encoding",
        /// The input is not JSON, or JSON nested too deep.
        Json => "json",
        /// The input is not YAML.
        Yaml => "yaml",
        /// A YAML or JSON value is not of the kind expected there.
        Shape => "shape",
        /// A required key is missing.
        MissingKey => "missing-key",
        /// A key the reader does not know.
        UnknownKey => "unknown-key",
        /// A value nested deeper than the reader allows.
        TooDeep => "too-deep",
        /// More diagnostics of one kind than are recorded.
        TooManyErrors => "too-many-errors",
    }
}

codes! {
    /// The DSL's syntax (schema, contracts, expressions).
    ParseCode as Parse {
        /// The text does not follow the grammar.
        Syntax => "syntax",
    }
}

codes! {
    /// The schema, the label ontology, the contracts and the expressions
    /// they hold, checked against each other.
    CheckCode as Check {
        /// An expression or declaration has the wrong type.
        Type => "type",
        /// A type name that the schema does not declare.
        UnknownType => "unknown-type",
        /// An evidence field that the schema does not declare.
        UnknownField => "unknown-field",
        /// An executor that the schema's `executors` block does not declare.
        UnknownExecutor => "unknown-executor",
        /// An executor role that the schema language does not have.
        UnknownRole => "unknown-role",
        /// An enum variant that its type does not declare.
        UnknownVariant => "unknown-variant",
        /// A label that the ontology does not hold.
        UnknownLabel => "unknown-label",
        /// A function that the expression language does not have.
        UnknownFunction => "unknown-function",
        /// A function called with the wrong number of arguments.
        Arity => "arity",
        /// A number outside the range its place allows.
        Range => "range",
        /// A name declared twice.
        Duplicate => "duplicate",
        /// A record type that contains itself.
        RecursiveRecord => "recursive-record",
        /// A tag on a schema field that the language does not know.
        UnknownTag => "unknown-tag",
        /// A field the engine binds to is declared with another type.
        BindingType => "binding-type",
        /// A field the engine binds to is not declared.
        MissingField => "missing-field",
        /// An enum variant the engine binds to is not declared.
        MissingVariant => "missing-variant",
        /// The schema cannot serve what is asked of it.
        Schema => "schema",
        /// A label written so that it names two ontology entries.
        AmbiguousLabel => "ambiguous-label",
        /// An ontology entry of a kind the ontology does not have.
        UnknownKind => "unknown-kind",
        /// A workflow with no stages.
        EmptyWorkflow => "empty-workflow",
        /// A contract without a clause it needs.
        MissingClause => "missing-clause",
        /// A workflow without a terminal stage.
        NoTerminal => "no-terminal",
        /// A terminal stage that is not the last.
        TerminalNotLast => "terminal-not-last",
        /// Two stages active at once.
        TwoActive => "two-active",
        /// An action that the contract language does not have.
        UnknownAction => "unknown-action",
        /// A stage status that the contract language does not have.
        UnknownStatus => "unknown-status",
        /// A stage's span of the instruction that is out of bounds.
        Span => "span",
        /// A stage that cannot be built as written.
        Stage => "stage",
    }
}

codes! {
    /// The rule files, the decision table compiled from them, and the
    /// table's coverage and reachability.
    RulesCode as Rules {
        /// A rule file's `hit_policy` that the compiler does not have.
        HitPolicy => "hit-policy",
        /// A rule name that is missing or not an identifier.
        Name => "name",
        /// An update that is not one of the table's kinds.
        Update => "update",
        /// A rule file of a version this engine does not read.
        Version => "version",
        /// A row's condition that cannot be compiled.
        Condition => "condition",
        /// Two rows that must be unique are not.
        Unique => "unique",
        /// A name declared twice.
        Duplicate => "duplicate",
        /// A rule set with no rows.
        EmptyTable => "empty-table",
        /// A rule file with no rows (a warning).
        EmptyRuleFile => "empty-rule-file",
        /// A number outside the range its place allows.
        Range => "range",
        /// An explanation template that names what the row cannot fill.
        Template => "template",
        /// A factor or context value of the wrong type.
        Type => "type",
        /// A factor that the rule files do not declare.
        UnknownFactor => "unknown-factor",
        /// A declared factor that no row reads (a warning).
        UnusedFactor => "unused-factor",
        /// Two rows that fire on the same input with different updates.
        Overlap => "overlap",
        /// An input on which no row fires.
        Uncovered => "uncovered",
        /// A row that no input can reach (a warning).
        UnreachableRow => "unreachable-row",
        /// The coverage analysis was too large to run (a warning).
        AnalysisSkipped => "analysis-skipped",
    }
}

codes! {
    /// An evidence packet read against the schema.
    EvidenceCode as Evidence {
        /// The packet is not an object of the schema's fields.
        Evidence => "evidence",
        /// A field that the schema does not declare.
        UnknownField => "unknown-field",
        /// A value of another type than its field's.
        EvidenceType => "evidence-type",
        /// A number outside the range its field allows.
        Range => "range",
        /// A label that the ontology does not hold.
        UnknownLabel => "unknown-label",
        /// An enum value that its type does not declare.
        UnknownValue => "unknown-value",
    }
}

codes! {
    /// Turning instructions into contracts: the LLM's replies, read against
    /// the schema's vocabulary.
    InstantiateCode as Instantiate {
        /// A reply that is not the JSON shape the prompt asks for.
        ReplyShape => "reply-shape",
        /// A reply's stage span that is not a span of the instruction.
        ReplySpan => "reply-span",
        /// A reply whose terminal stage is missing or not the last.
        ReplyTerminal => "reply-terminal",
        /// A reply that uses words outside its vocabulary.
        ReplyVocabulary => "reply-vocabulary",
    }
}

codes! {
    /// Running the engine and the tools built on it: traces and replays,
    /// fixtures, rule reloads, the LLM's replies, sessions of the service,
    /// and the harness's inputs.
    RunCode as Run {
        /// A trace that cannot be read, written or replayed.
        Trace => "trace",
        /// A fixture's packets out of sequence.
        Sequence => "sequence",
        /// A rule reload that would change the schema.
        ReloadSchema => "reload-schema",
        /// Watching the rule files failed.
        Watch => "watch",
        /// A service message that cannot be read.
        Message => "message",
        /// A service session that does not exist or cannot take the request.
        Session => "session",
        /// A service request's observations that cannot be used.
        Observations => "observations",
        /// An observation handed to a session that cannot be used.
        Observation => "observation",
        /// More of something than the service allows.
        TooMany => "too-many",
        /// A file or request the service does not allow a client (a path
        /// out of its folders, a trace name it will not create).
        Refused => "refused",
        /// A service client that has not proven who it is.
        Unauthenticated => "unauthenticated",
        /// An executor's report that cannot be read.
        Report => "report",
        /// A scene file that cannot be used.
        Scene => "scene",
        /// A data split that does not exist.
        Split => "split",
        /// A command used in a way it does not support.
        Usage => "usage",
        /// A data set (R2R, FGR2R, the buildings) that cannot be used.
        Data => "data",
        /// An episode that cannot be loaded or run.
        Episode => "episode",
        /// A run of an agent that failed.
        Run => "run",
        /// An instruction that could not be turned into contracts.
        Instantiate => "instantiate",
        /// A board that could not be drawn.
        Board => "board",
        /// A benchmark that could not run or be aggregated.
        Bench => "bench",
        /// A teacher-forced alignment that could not run.
        Align => "align",
        /// A belief study that could not run.
        Belief => "belief",
        /// Benchmark shards that could not be merged.
        Merge => "merge",
        /// A folder without the traces a command reads.
        NoTraces => "no-traces",
    }
}

/// A diagnostic's code: its phase and its class within the phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Code {
    /// Reading the input.
    Read(ReadCode),
    /// Parsing the DSL.
    Parse(ParseCode),
    /// Checking the schema, ontology and contracts.
    Check(CheckCode),
    /// Loading and compiling the rules.
    Rules(RulesCode),
    /// Reading an evidence packet.
    Evidence(EvidenceCode),
    /// Turning instructions into contracts.
    Instantiate(InstantiateCode),
    /// Running the engine and its tools.
    Run(RunCode),
}

impl Code {
    /// The stable kebab-case name the code renders as.
    pub const fn as_str(self) -> &'static str {
        match self {
            Code::Read(c) => c.as_str(),
            Code::Parse(c) => c.as_str(),
            Code::Check(c) => c.as_str(),
            Code::Rules(c) => c.as_str(),
            Code::Evidence(c) => c.as_str(),
            Code::Instantiate(c) => c.as_str(),
            Code::Run(c) => c.as_str(),
        }
    }

    /// The phase that found the problem: `read`, `parse`, `check`, `rules`,
    /// `evidence`, `instantiate` or `run`.
    pub const fn phase(self) -> &'static str {
        match self {
            Code::Read(_) => "read",
            Code::Parse(_) => "parse",
            Code::Check(_) => "check",
            Code::Rules(_) => "rules",
            Code::Evidence(_) => "evidence",
            Code::Instantiate(_) => "instantiate",
            Code::Run(_) => "run",
        }
    }
}

impl fmt::Display for Code {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Scripts read `--json` diagnostics by the code's name, as before codes
/// were typed.
impl Serialize for Code {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.as_str())
    }
}

impl PartialEq<&str> for Code {
    fn eq(&self, other: &&str) -> bool {
        self.as_str() == *other
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_kebab_case_and_unique_within_a_phase() {
        fn check(names: Vec<&'static str>) {
            let mut seen = std::collections::BTreeSet::new();
            for n in names {
                assert!(
                    !n.is_empty() && n.chars().all(|c| c.is_ascii_lowercase() || c == '-'),
                    "{n}"
                );
                assert!(seen.insert(n), "`{n}` twice in one phase");
            }
        }
        check(ReadCode::ALL.iter().map(|c| c.as_str()).collect());
        check(ParseCode::ALL.iter().map(|c| c.as_str()).collect());
        check(CheckCode::ALL.iter().map(|c| c.as_str()).collect());
        check(RulesCode::ALL.iter().map(|c| c.as_str()).collect());
        check(EvidenceCode::ALL.iter().map(|c| c.as_str()).collect());
        check(InstantiateCode::ALL.iter().map(|c| c.as_str()).collect());
        check(RunCode::ALL.iter().map(|c| c.as_str()).collect());
    }

    #[test]
    fn a_code_renders_and_serialises_as_its_name() {
        let c: Code = CheckCode::UnknownLabel.into();
        assert_eq!(c.to_string(), "unknown-label");
        assert_eq!(c.phase(), "check");
        assert_eq!(serde_json::to_string(&c).unwrap(), "\"unknown-label\"");
        assert!(c == "unknown-label");
    }
}
