//! `master_site` through its C ABI: see `fmus/site_c_abi.rs`.
#![allow(missing_docs)]

use master_site as fmu;

type SiteFmuModel = plant_fmu::MasterSiteModel;
const SIDE: teleop_sim::plant::Side = teleop_sim::plant::Side::Master;

include!("../../site_c_abi.rs");
