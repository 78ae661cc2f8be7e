//! `dob_teleop_3link`: the step path and every accessor allocate nothing through the C ABI; see
//! `fmus/controller_step_path.rs`.

use dob_teleop_3link::*;

type Family = controller_fmu::three_link::ThreeLink;
const N: usize = 3;

include!("../../controller_step_path.rs");
