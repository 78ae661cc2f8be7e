//! The loop that feeds actions to the executor, with the watchdog that aborts a hung call.

use crate::action::Action;
use crate::executor::{Executor, Outcome, World};
use crate::finding::Finding;
use crate::generate::Generator;
use crate::oracle::{Func, status as st};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};
use std::io::Write;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// Where actions come from.
pub trait Source {
    /// The next action, or `None` when the source is exhausted.
    fn next_action(&mut self, world: &World) -> Option<Action>;
}

impl Source for Generator {
    fn next_action(&mut self, world: &World) -> Option<Action> {
        Some(self.next(world))
    }
}

/// A recorded sequence.
#[derive(Debug, Clone)]
pub struct ListSource {
    actions: std::vec::IntoIter<Action>,
}

impl ListSource {
    /// Replays `actions` in order.
    pub fn new(actions: Vec<Action>) -> Self {
        Self {
            actions: actions.into_iter(),
        }
    }
}

impl Source for ListSource {
    fn next_action(&mut self, _world: &World) -> Option<Action> {
        self.actions.next()
    }
}

/// When to stop.
#[derive(Debug, Clone, Copy)]
pub struct DriveOptions {
    /// At most this many actions.
    pub calls: u64,
    /// Stop at this instant.
    pub deadline: Option<Instant>,
    /// Stop after the first action with a finding.
    pub stop_on_finding: bool,
}

/// Counts of one drive.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Actions run (skipped ones included).
    pub calls: u64,
    /// Actions skipped (they referred to something absent).
    pub skipped: u64,
    /// Per function, per status name, the number of calls.
    pub statuses: BTreeMap<String, BTreeMap<String, u64>>,
    /// Number of findings.
    pub findings: u64,
    /// Whether the sequence ended early at a finding that leaves memory undefined
    /// ([`crate::finding::taints`]).
    #[serde(default)]
    pub tainted: bool,
}

impl Summary {
    /// Adds `other` into `self`.
    pub fn merge(&mut self, other: &Summary) {
        self.calls += other.calls;
        self.skipped += other.skipped;
        self.findings += other.findings;
        self.tainted |= other.tainted;
        for (f, m) in &other.statuses {
            let e = self.statuses.entry(f.clone()).or_default();
            for (s, n) in m {
                *e.entry(s.clone()).or_default() += n;
            }
        }
    }

    /// The functions never called.
    pub fn uncalled(&self) -> Vec<&'static str> {
        Func::ALL
            .iter()
            .map(|f| f.name())
            .filter(|n| !self.statuses.contains_key(*n))
            .collect()
    }
}

/// What the drive reports as it goes.
#[derive(Debug)]
pub enum Event<'a> {
    /// About to run action number `index`.
    Call(u64, &'a Action),
    /// A violation found by action `index` (set in the finding).
    Finding(&'a Finding),
    /// A coverage feature reached for the first time.
    Feature(&'a str),
    /// Action `index` ran with this outcome, leaving `world`.
    Outcome(u64, &'a Outcome, &'a World),
}

/// Runs actions from `source` until it is exhausted or `opts` says stop.
pub fn drive(
    exec: &mut Executor<'_>,
    source: &mut dyn Source,
    opts: DriveOptions,
    watchdog: Option<&Watchdog>,
    on: &mut dyn FnMut(Event<'_>),
) -> Summary {
    let mut summary = Summary::default();
    let mut seen = BTreeSet::new();
    let mut index = 0u64;
    while index < opts.calls {
        if opts.deadline.is_some_and(|d| Instant::now() >= d) {
            break;
        }
        let Some(action) = source.next_action(&exec.world) else {
            break;
        };
        on(Event::Call(index, &action));
        let func = action.call.func();
        if let Some(w) = watchdog {
            w.enter(index, func);
        }
        let outcome = exec.execute(&action);
        if let Some(w) = watchdog {
            w.leave();
        }
        summary.calls += 1;
        if outcome.skipped {
            summary.skipped += 1;
        } else {
            let status = outcome.status.map_or("void", st::name);
            *summary
                .statuses
                .entry(func.name().to_owned())
                .or_default()
                .entry(status.to_owned())
                .or_default() += 1;
        }
        for feature in &outcome.features {
            if seen.insert(feature.clone()) {
                on(Event::Feature(feature));
            }
        }
        on(Event::Outcome(index, &outcome, &exec.world));
        let found = !outcome.findings.is_empty();
        let tainted = outcome.findings.iter().any(crate::finding::taints);
        for mut f in outcome.findings {
            f.index = Some(index);
            summary.findings += 1;
            on(Event::Finding(&f));
        }
        index += 1;
        if tainted {
            summary.tainted = true;
            break;
        }
        if found && opts.stop_on_finding {
            break;
        }
    }
    summary
}

struct Shared {
    index: AtomicU64,
    func: AtomicU64,
    started_ms: AtomicU64,
    stop: AtomicBool,
}

/// Aborts the process when one FMU call runs longer than the limit, after printing the call
/// index (and, in the child protocol, an `H <index>` line the supervisor reads).
pub struct Watchdog {
    shared: Arc<Shared>,
    origin: Instant,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Watchdog {
    /// Starts the watchdog thread. `label` (seed, epoch) goes into the message.
    pub fn start(limit: Duration, protocol: bool, label: String) -> Self {
        let shared = Arc::new(Shared {
            index: AtomicU64::new(0),
            func: AtomicU64::new(0),
            started_ms: AtomicU64::new(0),
            stop: AtomicBool::new(false),
        });
        let origin = Instant::now();
        let s = Arc::clone(&shared);
        let poll = (limit / 20).clamp(Duration::from_millis(5), Duration::from_millis(100));
        let thread = std::thread::spawn(move || {
            while !s.stop.load(Ordering::Relaxed) {
                // Parked, so that Drop wakes it at once instead of waiting for the poll.
                std::thread::park_timeout(poll);
                let started = s.started_ms.load(Ordering::Acquire);
                let now = origin.elapsed().as_millis() as u64 + 1;
                if started != 0 && now.saturating_sub(started) > limit.as_millis() as u64 {
                    let index = s.index.load(Ordering::Acquire);
                    let func = Func::ALL
                        .get(s.func.load(Ordering::Acquire) as usize)
                        .map_or("?", |f| f.name());
                    if protocol {
                        let mut o = std::io::stdout().lock();
                        let _ = writeln!(o, "H {index}");
                        let _ = o.flush();
                    }
                    eprintln!(
                        "fmi-fuzz watchdog: call #{index} ({func}) has run longer than {:.1} s \
                         ({label}); aborting",
                        limit.as_secs_f64()
                    );
                    std::process::abort();
                }
            }
        });
        Self {
            shared,
            origin,
            thread: Some(thread),
        }
    }

    fn enter(&self, index: u64, func: Func) {
        self.shared.index.store(index, Ordering::Release);
        self.shared.func.store(func as u64, Ordering::Release);
        let now = self.origin.elapsed().as_millis() as u64 + 1;
        self.shared.started_ms.store(now, Ordering::Release);
    }

    fn leave(&self) {
        self.shared.started_ms.store(0, Ordering::Release);
    }
}

impl Drop for Watchdog {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            t.thread().unpark();
            let _ = t.join();
        }
    }
}
