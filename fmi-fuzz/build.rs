//! Compiles the host's C callbacks (the printf-style logger and the memory functions).

fn main() {
    println!("cargo::rerun-if-changed=csrc/callbacks.c");
    cc::Build::new()
        .file("csrc/callbacks.c")
        .warnings(true)
        .extra_warnings(true)
        .flag_if_supported("-std=c99")
        .compile("fmi_fuzz_callbacks");
}
