//! `slave_site` through its C ABI: see `fmus/site_c_abi.rs`.
#![allow(missing_docs)]

use slave_site as fmu;

type SiteFmuModel = plant_fmu::SlaveSiteModel;
type NativeSite = teleop_sim::analytic_site::AnalyticSite;
const SIDE: teleop_sim::plant::Side = teleop_sim::plant::Side::Slave;
const N: usize = 2;

/// The start values: the paper scenario's site.
fn cases() -> Vec<Case> {
    vec![Case {
        what: "paper",
        reals: vec![],
        ints: vec![],
        native: plant_fmu::table::paper().analytic_site(SIDE).unwrap(),
        contact: false,
    }]
}

include!("../../site_c_abi.rs");
