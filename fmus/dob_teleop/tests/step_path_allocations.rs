//! `dob_teleop`: the step path and every accessor allocate nothing through the C ABI; see
//! `fmus/controller_step_path.rs`.

use dob_teleop::*;

type Family = controller_fmu::two_link::TwoLink;
const N: usize = 2;

include!("../../controller_step_path.rs");
