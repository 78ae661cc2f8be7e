//! Writes the controller's `modelDescription.xml` to the path given as the only argument
//! (default: stdout).

fn main() -> std::io::Result<()> {
    let md = controller_fmu::description();
    match std::env::args_os().nth(1) {
        Some(path) => md.write(path),
        None => {
            print!("{}", md.xml());
            Ok(())
        }
    }
}
