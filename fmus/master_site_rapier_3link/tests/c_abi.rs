//! `master_site_rapier_3link` through its C ABI: see `fmus/site_rapier_c_abi.rs`.
#![allow(missing_docs)]

use master_site_rapier_3link as fmu;

type SiteFmuModel = plant_fmu::MasterSiteRapier3LinkModel;
const SIDE: teleop_sim::plant::Side = teleop_sim::plant::Side::Master;
const N: usize = 3;

include!("../../rapier_3link_contact.rs");

include!("../../site_rapier_c_abi.rs");
