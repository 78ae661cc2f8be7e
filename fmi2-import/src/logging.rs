//! The logger callback the host gives every instance, and the per-instance message buffers.
//!
//! FMI's logger is a printf-style C-variadic function. Stable Rust cannot define one, so the
//! callback is C (`csrc/logger.c`, built with the `cc` crate): it formats the FMU's format
//! with its arguments (`vsnprintf`) and forwards the text to [`fmi2_import_log_forward`] here.
//!
//! `componentEnvironment` is the address of the instance's [`LogSink`]. The forwarder looks
//! the address up in a registry of live sinks before touching it, so a wrong environment
//! pointer passed back by an FMU is detected (its messages go to [`stray_messages`]) instead
//! of being dereferenced. A sink may carry a hook ([`LogSink::set_hook`]) that runs on every
//! message with no lock held, so it may call back into the FMU (or free the instance).
//!
//! An FMU cannot make the host's memory grow without bound through its logger: a message is
//! kept to [`MAX_MESSAGE_BYTES`] (longer ones are cut and say so), and a sink holds the latest
//! [`MAX_MESSAGES`] messages (older ones are dropped and counted, [`LogSink::dropped`]), as does
//! the stray list.

use crate::error::Status;
use fmi2_sys::*;
use std::collections::VecDeque;
use std::ffi::{CStr, c_char, c_void};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError, Weak};

/// The longest message text (and format) kept, in bytes; `csrc/logger.c`'s `LOG_MAX` is this
/// plus the terminating NUL. Long enough for any diagnostic, short enough that a sink at
/// [`MAX_MESSAGES`] stays below a gigabyte even if every message is this long.
pub const MAX_MESSAGE_BYTES: usize = 65_535;

/// The most messages a sink (and the stray list) holds; the oldest go first. An FMU that logs
/// on every step of a long run with logging on still leaves its latest messages, the ones an
/// error report needs.
pub const MAX_MESSAGES: usize = 10_000;

/// One message received by the logger.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogMessage {
    /// `instanceName` as the FMU passed it.
    pub instance_name: String,
    /// The status argument.
    pub status: Status,
    /// The category argument.
    pub category: String,
    /// The message as passed (a printf format).
    pub raw: String,
    /// The message as printf prints it, with the FMU's arguments.
    pub message: String,
    /// Whether the format contained a conversion other than `%%`, i.e. the FMU passed printf
    /// arguments (formatted into [`LogMessage::message`]). An FMU that logs plain text escapes
    /// every `%` and never sets this.
    pub unformatted_conversions: bool,
}

/// A sink's hook: runs on each message after it is stored (a message logged while the hook
/// runs is stored but not passed to the hook again).
pub type Hook = Box<dyn FnMut(&LogMessage) + Send>;

/// The latest messages of a sink, numbered from 0 (since the last clear) so that
/// [`LogSink::since`] stays right when old ones are dropped.
#[derive(Default)]
struct Held {
    messages: VecDeque<LogMessage>,
    /// How many were received since the last clear (held or dropped).
    received: usize,
}

impl Held {
    fn push(&mut self, m: LogMessage) {
        if self.messages.len() == MAX_MESSAGES {
            self.messages.pop_front();
        }
        self.messages.push_back(m);
        self.received += 1;
    }

    fn dropped(&self) -> usize {
        self.received - self.messages.len()
    }
}

/// The messages of one instance.
#[derive(Default)]
pub struct LogSink {
    messages: Mutex<Held>,
    hook: Mutex<Option<Hook>>,
}

impl std::fmt::Debug for LogSink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LogSink")
            .field("messages", &self.len())
            .finish()
    }
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // A panic while holding the lock cannot leave a Vec inconsistent: keep using it.
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

static LIVE: Mutex<Vec<(usize, Weak<LogSink>)>> = Mutex::new(Vec::new());
static STRAY: Mutex<Held> = Mutex::new(Held {
    messages: VecDeque::new(),
    received: 0,
});

impl LogSink {
    /// A new, registered sink.
    pub fn new() -> Arc<Self> {
        let sink = Arc::new(Self::default());
        lock(&LIVE).push((Arc::as_ptr(&sink) as usize, Arc::downgrade(&sink)));
        sink
    }

    /// The environment pointer that identifies this sink.
    pub fn environment(self: &Arc<Self>) -> fmi2ComponentEnvironment {
        Arc::as_ptr(self).cast_mut().cast()
    }

    /// Removes the sink from the registry (before the last `Arc` is dropped).
    pub fn unregister(self: &Arc<Self>) {
        let me = Arc::as_ptr(self) as usize;
        lock(&LIVE).retain(|(addr, _)| *addr != me);
    }

    /// Runs `hook` on every later message (after it is stored), with no lock held.
    pub fn set_hook(&self, hook: Hook) {
        *lock(&self.hook) = Some(hook);
    }

    /// Removes the hook.
    pub fn clear_hook(&self) {
        *lock(&self.hook) = None;
    }

    /// The messages held (the latest [`MAX_MESSAGES`] since the last clear).
    pub fn messages(&self) -> Vec<LogMessage> {
        lock(&self.messages).messages.iter().cloned().collect()
    }

    /// The number of messages received since the last clear, held or dropped: the index the
    /// next message gets (see [`LogSink::since`]).
    pub fn len(&self) -> usize {
        lock(&self.messages).received
    }

    /// Whether no message was received since the last clear.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// How many of the messages received since the last clear were dropped to keep the
    /// latest [`MAX_MESSAGES`].
    pub fn dropped(&self) -> usize {
        lock(&self.messages).dropped()
    }

    /// The held messages with index `from` or later (indices as [`LogSink::len`] counts).
    pub fn since(&self, from: usize) -> Vec<LogMessage> {
        let held = lock(&self.messages);
        let skip = from.saturating_sub(held.dropped());
        held.messages.iter().skip(skip).cloned().collect()
    }

    /// Takes every held message out of the sink (a clear).
    pub fn take(&self) -> Vec<LogMessage> {
        std::mem::take(&mut *lock(&self.messages)).messages.into()
    }

    /// Drops every message and restarts the count.
    pub fn clear(&self) {
        *lock(&self.messages) = Held::default();
    }
}

/// Messages whose `componentEnvironment` was not a live sink of this host (the latest
/// [`MAX_MESSAGES`]).
pub fn stray_messages() -> Vec<LogMessage> {
    lock(&STRAY).messages.iter().cloned().collect()
}

/// Whether a printf format contains a conversion other than `%%`.
fn has_conversions(format: &str) -> bool {
    let mut chars = format.chars();
    while let Some(c) = chars.next() {
        if c == '%' && chars.next() != Some('%') {
            return true;
        }
    }
    false
}

/// A C string as text of at most [`MAX_MESSAGE_BYTES`] (plus the note saying it was cut);
/// `full_length` is the length before the C logger cut it, if it did.
fn text(p: *const c_char, full_length: usize) -> String {
    if p.is_null() {
        return String::new();
    }
    // SAFETY: the FMU passes NUL-terminated strings valid for the duration of the call
    // (FMI 2.0 §2.1.5, fmi2CallbackLogger), and the C logger passes its own buffer.
    let bytes = unsafe { CStr::from_ptr(p) }.to_bytes();
    let full = full_length.max(bytes.len());
    if full <= MAX_MESSAGE_BYTES && bytes.len() == full {
        return String::from_utf8_lossy(bytes).into_owned();
    }
    let kept = &bytes[..bytes.len().min(MAX_MESSAGE_BYTES)];
    format!(
        "{} [cut: {full} bytes, the host keeps {MAX_MESSAGE_BYTES}]",
        String::from_utf8_lossy(kept)
    )
}

/// Called by the C logger with the formatted message.
#[unsafe(no_mangle)]
pub extern "C" fn fmi2_import_log_forward(
    environment: *mut c_void,
    instance_name: *const c_char,
    status: fmi2Status,
    category: *const c_char,
    message: *const c_char,
    format: *const c_char,
    full_length: usize,
) {
    let raw = text(format, 0);
    let entry = LogMessage {
        instance_name: text(instance_name, 0),
        // An out-of-range status is itself worth seeing; map it to Fatal.
        status: Status::from_raw(status).unwrap_or(Status::Fatal),
        category: text(category, 0),
        unformatted_conversions: has_conversions(&raw),
        raw,
        message: text(message, full_length),
    };
    let sink = lock(&LIVE)
        .iter()
        .find(|(addr, _)| *addr == environment as usize)
        .and_then(|(_, w)| w.upgrade());
    let Some(sink) = sink else {
        lock(&STRAY).push(entry);
        return;
    };
    lock(&sink.messages).push(entry.clone());
    // No lock is held while the hook runs: it may call into the FMU, which logs again.
    let hook = lock(&sink.hook).take();
    if let Some(mut hook) = hook {
        hook(&entry);
        let mut slot = lock(&sink.hook);
        if slot.is_none() {
            *slot = Some(hook);
        }
    }
}

unsafe extern "C" {
    /// `csrc/logger.c`.
    fn fmi2_import_logger(
        environment: fmi2ComponentEnvironment,
        instance_name: fmi2String,
        status: fmi2Status,
        category: fmi2String,
        format: fmi2String,
        ...
    );
}

/// The callback to put into `fmi2CallbackFunctions::logger`: the C-variadic logger.
pub fn logger() -> fmi2CallbackLogger {
    Some(fmi2_import_logger)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn conversions_other_than_percent_percent_are_flagged() {
        assert!(!has_conversions("50%% done"));
        assert!(has_conversions("a %s b"));
        assert!(has_conversions("end %"));
    }

    #[test]
    fn variadic_arguments_are_formatted_like_printf() {
        // An FMU may pass printf arguments: `%d` of a C int, `%s` of a string, `%.3f` of a
        // double, `%%` (what C's printf prints for these, written out by hand).
        let sink = LogSink::new();
        let log = logger().unwrap();
        // SAFETY: the format's conversions match the variadic arguments passed.
        unsafe {
            log(
                sink.environment(),
                c"inst".as_ptr(),
                fmi2Warning,
                c"logStatusWarning".as_ptr(),
                c"%d of %s at %.3f (100%%)".as_ptr(),
                3 as std::ffi::c_int,
                c"abc".as_ptr(),
                2.5f64,
            );
        }
        let m = sink.messages();
        assert_eq!(m[0].message, "3 of abc at 2.500 (100%)");
        assert_eq!(m[0].raw, "%d of %s at %.3f (100%%)");
        assert!(m[0].unformatted_conversions);
        // Longer than the C logger's stack buffer (1024 bytes): formatted on the heap.
        let long = "x".repeat(3000);
        let long_c = std::ffi::CString::new(long.clone()).unwrap();
        // SAFETY: one `%s` with one string argument.
        unsafe {
            log(
                sink.environment(),
                c"inst".as_ptr(),
                fmi2OK,
                c"logEvents".as_ptr(),
                c"<%s>".as_ptr(),
                long_c.as_ptr(),
            );
        }
        assert_eq!(sink.messages()[1].message, format!("<{long}>"));
        sink.unregister();
    }

    #[test]
    fn a_message_longer_than_the_limit_is_cut_and_says_how_long_it_was() {
        let sink = LogSink::new();
        let long = std::ffi::CString::new("y".repeat(1 << 20)).unwrap();
        // SAFETY: one `%s` with one string argument.
        unsafe {
            (logger().unwrap())(
                sink.environment(),
                c"inst".as_ptr(),
                fmi2OK,
                c"logEvents".as_ptr(),
                c"%s".as_ptr(),
                long.as_ptr(),
            );
        }
        let m = &sink.messages()[0].message;
        // The first MAX_MESSAGE_BYTES bytes of the formatted text, then the note with the
        // length printf would have printed: the argument's 2^20 bytes.
        let (kept, note) = m.split_at(MAX_MESSAGE_BYTES);
        assert!(kept.bytes().all(|b| b == b'y'));
        assert_eq!(note, " [cut: 1048576 bytes, the host keeps 65535]");
        sink.unregister();
    }

    #[test]
    fn a_sink_keeps_the_latest_messages_and_counts_the_dropped_ones() {
        let sink = LogSink::new();
        let log = logger().unwrap();
        let extra = 5;
        for i in 0..MAX_MESSAGES + extra {
            let text = std::ffi::CString::new(format!("m{i}")).unwrap();
            // SAFETY: the text goes through one `%s`.
            unsafe {
                log(
                    sink.environment(),
                    c"i".as_ptr(),
                    fmi2OK,
                    c"c".as_ptr(),
                    c"%s".as_ptr(),
                    text.as_ptr(),
                )
            };
        }
        assert_eq!(sink.len(), MAX_MESSAGES + extra);
        assert_eq!(sink.dropped(), extra);
        let held = sink.messages();
        assert_eq!(held.len(), MAX_MESSAGES);
        assert_eq!(held[0].message, format!("m{extra}"));
        // Indices count every message received, so `since` of a recent index is exact...
        let last: Vec<String> = sink
            .since(MAX_MESSAGES + extra - 2)
            .into_iter()
            .map(|m| m.message)
            .collect();
        assert_eq!(
            last,
            [
                format!("m{}", MAX_MESSAGES + 3),
                format!("m{}", MAX_MESSAGES + 4)
            ]
        );
        // ...and one older than the oldest held gives every held message.
        assert_eq!(sink.since(0).len(), MAX_MESSAGES);
        sink.clear();
        assert_eq!((sink.len(), sink.dropped()), (0, 0));
        sink.unregister();
    }

    #[test]
    fn messages_reach_their_sink_and_unknown_environments_are_stray() {
        let sink = LogSink::new();
        let log = logger().unwrap();
        // SAFETY: all strings are NUL-terminated and live across the call; no conversion.
        unsafe {
            log(
                sink.environment(),
                c"inst".as_ptr(),
                fmi2Error,
                c"logStatusError".as_ptr(),
                c"value 100%% off".as_ptr(),
            );
        }
        let m = sink.messages();
        assert_eq!(m.len(), 1);
        assert_eq!(m[0].message, "value 100% off");
        assert_eq!(
            (m[0].status, m[0].instance_name.as_str()),
            (Status::Error, "inst")
        );
        // An address that is not a registered sink is never dereferenced.
        let bogus = 0x10usize as fmi2ComponentEnvironment;
        // SAFETY: as above.
        unsafe {
            log(
                bogus,
                c"stray-test-instance".as_ptr(),
                fmi2OK,
                c"logEvents".as_ptr(),
                c"hello".as_ptr(),
            )
        };
        assert!(
            stray_messages()
                .iter()
                .any(|m| m.instance_name == "stray-test-instance")
        );
        sink.unregister();
    }

    #[test]
    fn a_hook_sees_every_message_and_may_log_again() {
        let sink = LogSink::new();
        let log = logger().unwrap();
        let env = sink.environment() as usize;
        let seen = Arc::new(Mutex::new(Vec::new()));
        let s2 = Arc::clone(&seen);
        sink.set_hook(Box::new(move |m| {
            s2.lock().unwrap().push(m.message.clone());
            if m.message == "first" {
                // Re-entrant: the hook logs to the same sink (no lock is held).
                // SAFETY: plain strings, no conversion.
                unsafe {
                    (logger().unwrap())(
                        env as fmi2ComponentEnvironment,
                        c"i".as_ptr(),
                        fmi2OK,
                        c"c".as_ptr(),
                        c"second".as_ptr(),
                    )
                };
            }
        }));
        // SAFETY: plain strings, no conversion.
        unsafe {
            log(
                sink.environment(),
                c"i".as_ptr(),
                fmi2OK,
                c"c".as_ptr(),
                c"first".as_ptr(),
            )
        };
        assert_eq!(sink.len(), 2);
        // The nested message ran without the hook (it was taken while running).
        assert_eq!(*seen.lock().unwrap(), ["first"]);
        sink.unregister();
    }
}
