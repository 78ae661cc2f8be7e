//! `slave_site_rapier` through its C ABI: see `fmus/site_rapier_c_abi.rs`.
#![allow(missing_docs)]

use slave_site_rapier as fmu;

type SiteFmuModel = plant_fmu::SlaveSiteRapierModel;
const SIDE: teleop_sim::plant::Side = teleop_sim::plant::Side::Slave;
const N: usize = 2;

include!("../../rapier_contact.rs");

include!("../../site_rapier_c_abi.rs");
