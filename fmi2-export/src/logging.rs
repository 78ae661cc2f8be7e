//! Log categories, `fmi2SetDebugLogging` and the per-call message buffer.
//!
//! Messages are never sent while a call runs: they are buffered in the instance's [`Log`] and
//! handed to the master's logger after the call has released the instance (see
//! [`crate::abi`]). On the success path nothing is formatted or allocated unless `logCalls`
//! or `logEvents` is on.
//!
//! The layer logs to the categories of [`CATEGORIES`]; every model description lists them
//! (checked at instantiation, [`crate::check_model`]). Status messages (`logStatusError`,
//! `logStatusWarning`, `logStatusDiscard`) are on from the start; `logEvents` (state changes)
//! and `logCalls` (every successful call) follow `loggingOn` of `fmi2Instantiate`;
//! `fmi2SetDebugLogging` switches the named categories (every category if none is named),
//! and `logAll` enables every category.

use crate::state_machine::Function;
use crate::status::Status;
use modeldesc::{LogCategory, ModelDescription};

/// State changes, e.g. `fmi2ExitInitializationMode: initializationMode -> stepComplete`.
pub const EVENTS: &str = "logEvents";
/// Calls that return `fmi2Warning`.
pub const WARNING: &str = "logStatusWarning";
/// Calls that return `fmi2Error` or `fmi2Fatal`.
pub const ERROR: &str = "logStatusError";
/// Calls that return `fmi2Discard`.
pub const DISCARD: &str = "logStatusDiscard";
/// Every category.
pub const ALL: &str = "logAll";
/// Every successful call.
pub const CALLS: &str = "logCalls";

/// The categories the layer logs to, with their descriptions, for a model's description.
pub fn categories() -> Vec<LogCategory> {
    [
        (
            EVENTS,
            "Mode changes, parameter changes and theorem reports",
        ),
        (WARNING, "Calls that return fmi2Warning"),
        (ERROR, "Calls that return fmi2Error or fmi2Fatal"),
        (DISCARD, "Calls that return fmi2Discard"),
        (ALL, "Every message of every category"),
        (CALLS, "Every FMI function call with its arguments"),
    ]
    .into_iter()
    .map(|(name, description)| LogCategory {
        name: name.into(),
        description: description.into(),
    })
    .collect()
}

/// The names of [`categories`].
pub const CATEGORIES: [&str; 6] = [EVENTS, WARNING, ERROR, DISCARD, ALL, CALLS];

/// One buffered message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Message {
    /// The status passed to the logger.
    pub status: Status,
    /// The category.
    pub category: &'static str,
    /// The text (not yet `%`-escaped).
    pub text: String,
}

/// Bit masks of the layer's categories among the description's.
#[derive(Debug, Clone, Copy)]
struct Bits {
    events: u64,
    warning: u64,
    error: u64,
    discard: u64,
    all: u64,
    calls: u64,
}

/// An instance's logging: which categories are on and the messages of the current call.
#[derive(Debug, Clone)]
pub struct Log {
    md: &'static ModelDescription,
    bits: Bits,
    enabled: u64,
    function: Function,
    worst: Status,
    pending: Vec<Message>,
}

impl Log {
    /// The initial switches for `loggingOn` (status categories always on), or the name of a
    /// layer category the description lacks (or a description with more than 64 categories).
    pub(crate) fn new(md: &'static ModelDescription, logging_on: bool) -> Result<Self, String> {
        let cats = md.log_categories();
        if cats.len() > 64 {
            return Err(format!("{} log categories (at most 64)", cats.len()));
        }
        let bit = |name: &str| -> Result<u64, String> {
            cats.iter()
                .position(|c| c.name == name)
                .map(|i| 1u64 << i)
                .ok_or_else(|| format!("log category {name} is missing"))
        };
        let bits = Bits {
            events: bit(EVENTS)?,
            warning: bit(WARNING)?,
            error: bit(ERROR)?,
            discard: bit(DISCARD)?,
            all: bit(ALL)?,
            calls: bit(CALLS)?,
        };
        let every = if cats.len() == 64 {
            u64::MAX
        } else {
            (1u64 << cats.len()) - 1
        };
        let optional = bits.events | bits.calls | bits.all;
        let enabled = if logging_on { every } else { every & !optional };
        Ok(Self {
            md,
            bits,
            enabled,
            function: Function::FreeInstance,
            worst: Status::Ok,
            pending: Vec::new(),
        })
    }

    /// Starts a call of `function`: the status floor is `fmi2OK` again.
    #[inline]
    pub(crate) fn begin(&mut self, function: Function) {
        self.function = function;
        self.worst = Status::Ok;
    }

    /// The worst status a message of this call asked for.
    #[inline]
    pub(crate) fn worst(&self) -> Status {
        self.worst
    }

    /// The function being called.
    pub fn function(&self) -> Function {
        self.function
    }

    fn mask(&self, category: &str) -> u64 {
        match category {
            EVENTS => self.bits.events,
            WARNING => self.bits.warning,
            ERROR => self.bits.error,
            DISCARD => self.bits.discard,
            ALL => self.bits.all,
            CALLS => self.bits.calls,
            other => self
                .md
                .log_categories()
                .iter()
                .position(|c| c.name == other)
                .map_or(0, |i| 1 << i),
        }
    }

    /// Whether messages of `category` reach the master (`logAll` enables every category).
    #[inline]
    pub fn is_enabled(&self, category: &str) -> bool {
        self.enabled & (self.mask(category) | self.bits.all) != 0
    }

    #[inline]
    pub(crate) fn calls_enabled(&self) -> bool {
        self.enabled & (self.bits.calls | self.bits.all) != 0
    }

    #[inline]
    pub(crate) fn events_enabled(&self) -> bool {
        self.enabled & (self.bits.events | self.bits.all) != 0
    }

    /// Queues `text` under `category` (a category of the description) if it is enabled;
    /// `status` also raises the call's status (a `fmi2Warning` message makes the call return
    /// `fmi2Warning`).
    pub fn message(&mut self, status: Status, category: &str, text: impl FnOnce() -> String) {
        self.worst = self.worst.max(status);
        if !self.is_enabled(category) {
            return;
        }
        // The description's copy of the name lives as long as the program.
        let category = self
            .md
            .log_categories()
            .iter()
            .find(|c| c.name == category)
            .map_or(ERROR, |c| c.name.as_str());
        self.pending.push(Message {
            status,
            category,
            text: text(),
        });
    }

    /// A warning: the call returns `fmi2Warning`; the text is prefixed with the function name.
    pub fn warning(&mut self, text: impl std::fmt::Display) {
        let f = self.function;
        self.message(Status::Warning, WARNING, || format!("{f}: {text}"));
    }

    /// A `logEvents` message (formatted only when the category is on), prefixed with the
    /// function name.
    pub fn event(&mut self, text: impl FnOnce() -> String) {
        let f = self.function;
        self.message(Status::Ok, EVENTS, || format!("{f}: {}", text()));
    }

    /// An error or fatal message of the layer (already prefixed); does not change the status
    /// floor (the failing call sets its status itself).
    pub(crate) fn failure(&mut self, status: Status, text: String) {
        if self.is_enabled(ERROR) {
            self.pending.push(Message {
                status,
                category: self.category_name(ERROR),
                text,
            });
        }
    }

    /// A discard message (already prefixed).
    pub(crate) fn discard(&mut self, text: String) {
        self.worst = self.worst.max(Status::Discard);
        if self.is_enabled(DISCARD) {
            self.pending.push(Message {
                status: Status::Discard,
                category: self.category_name(DISCARD),
                text,
            });
        }
    }

    fn category_name(&self, name: &str) -> &'static str {
        self.md
            .log_categories()
            .iter()
            .find(|c| c.name == name)
            .map_or(ERROR, |c| c.name.as_str())
    }

    /// `fmi2SetDebugLogging`: switches the named categories (every one if `names` is empty);
    /// returns the names that are not categories of the description.
    pub(crate) fn set(&mut self, on: bool, names: &[&str]) -> Vec<String> {
        let cats = self.md.log_categories();
        let mut unknown = Vec::new();
        if names.is_empty() {
            for i in 0..cats.len() {
                self.switch(1 << i, on);
            }
        }
        for name in names {
            match cats.iter().position(|c| c.name == *name) {
                Some(i) => self.switch(1 << i, on),
                None => unknown.push((*name).to_owned()),
            }
        }
        unknown
    }

    fn switch(&mut self, bit: u64, on: bool) {
        if on {
            self.enabled |= bit;
        } else {
            self.enabled &= !bit;
        }
    }

    /// Whether messages are waiting.
    #[inline]
    pub(crate) fn has_pending(&self) -> bool {
        !self.pending.is_empty()
    }

    /// Takes the messages of the call (allocation-free when there are none).
    pub(crate) fn take(&mut self) -> Vec<Message> {
        if self.pending.is_empty() {
            Vec::new()
        } else {
            std::mem::take(&mut self.pending)
        }
    }
}

/// `text` as a printf format that prints `text`: every `%` doubled.
pub fn printf_escaped(text: &str) -> String {
    text.replace('%', "%%")
}
