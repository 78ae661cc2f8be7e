//! `master_site_3link` through its C ABI: see `fmus/site_c_abi.rs`.
#![allow(missing_docs)]

use master_site_3link as fmu;

type SiteFmuModel = plant_fmu::MasterSite3LinkModel;
type NativeSite = plant_fmu::three_link::ThreeLinkSite;
const SIDE: teleop_sim::plant::Side = teleop_sim::plant::Side::Master;
const N: usize = 3;

/// The start values: the default three-link master with the hand (built from
/// `three_link::default_spec`, not from the table).
fn cases() -> Vec<Case> {
    vec![Case {
        what: "default",
        reals: vec![],
        ints: vec![],
        native: plant_fmu::three_link::default_site(SIDE),
        contact: false,
    }]
}

include!("../../site_c_abi.rs");
