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

use crate::error::Status;
use fmi2_sys::*;
use std::ffi::{CStr, c_char, c_void};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError, Weak};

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

/// The messages of one instance.
#[derive(Default)]
pub struct LogSink {
    messages: Mutex<Vec<LogMessage>>,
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
static STRAY: Mutex<Vec<LogMessage>> = Mutex::new(Vec::new());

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

    /// Every message so far.
    pub fn messages(&self) -> Vec<LogMessage> {
        lock(&self.messages).clone()
    }

    /// The number of messages so far.
    pub fn len(&self) -> usize {
        lock(&self.messages).len()
    }

    /// Whether no message was received.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The messages from index `from` on.
    pub fn since(&self, from: usize) -> Vec<LogMessage> {
        lock(&self.messages)
            .get(from..)
            .map(<[_]>::to_vec)
            .unwrap_or_default()
    }

    /// Takes every message out of the sink.
    pub fn take(&self) -> Vec<LogMessage> {
        std::mem::take(&mut *lock(&self.messages))
    }

    /// Drops every message.
    pub fn clear(&self) {
        lock(&self.messages).clear();
    }
}

/// Messages whose `componentEnvironment` was not a live sink of this host.
pub fn stray_messages() -> Vec<LogMessage> {
    lock(&STRAY).clone()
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

fn text(p: *const c_char) -> String {
    if p.is_null() {
        return String::new();
    }
    // SAFETY: the FMU passes NUL-terminated strings valid for the duration of the call
    // (FMI 2.0 §2.1.5, fmi2CallbackLogger), and the C logger passes its own buffer.
    unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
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
) {
    let raw = text(format);
    let entry = LogMessage {
        instance_name: text(instance_name),
        // An out-of-range status is itself worth seeing; map it to Fatal.
        status: Status::from_raw(status).unwrap_or(Status::Fatal),
        category: text(category),
        unformatted_conversions: has_conversions(&raw),
        raw,
        message: text(message),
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
