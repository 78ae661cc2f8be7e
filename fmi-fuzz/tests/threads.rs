//! 8 threads, each with its own instances of a packaged FMU (through its C ABI), give the same
//! statuses, Real values (bit for bit) and log messages as one thread running the same
//! sequences one after the other.

mod common;

#[test]
fn eight_threads_match_one_thread_bit_for_bit_on_every_packaged_fmu() {
    for path in common::packaged_fmus() {
        let fmu = fmi_fuzz::FmuFile::open(&path).unwrap();
        let r = fmi_fuzz::threads::check(&fmu, 8, 150, 2)
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert_eq!(r.threads, 8);
        // Non-vacuous: every thread read Real values on every step of both instances.
        assert!(r.values > 8 * 2 * 150, "{r:?}");
    }
}
