//! `slave_site` through its C ABI: see `fmus/site_c_abi.rs`.
#![allow(missing_docs)]

use slave_site as fmu;

type SiteFmuModel = plant_fmu::SlaveSiteModel;
const SIDE: teleop_sim::plant::Side = teleop_sim::plant::Side::Slave;

include!("../../site_c_abi.rs");
