//! Compiles the C-variadic logger (`csrc/logger.c`): stable Rust cannot define a C-variadic
//! function, and FMI's `fmi2CallbackLogger` is one.

fn main() {
    println!("cargo::rerun-if-changed=csrc/logger.c");
    cc::Build::new()
        .file("csrc/logger.c")
        .warnings(true)
        .extra_warnings(true)
        .compile("fmi2_import_logger");
}
