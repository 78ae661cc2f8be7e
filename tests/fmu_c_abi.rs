//! Every FMU model through its C ABI, in this process (`c_abi/instance.rs`: the functions of
//! `fmi2-export` each FMU binary's exported symbols forward to), with a counting allocator
//! (`support/counting.rs`): the site models bit for bit their native sites and their heap use
//! on the step path (`c_abi/site.rs`, with the runs of `c_abi/cases.rs`), the controller
//! models' allocation-free step path (`c_abi/controller.rs`). One module per model below
//! (family, side, backend), the same tests in each.

#[path = "c_abi/cases.rs"]
mod cases;
#[path = "c_abi/controller.rs"]
mod controller;
#[path = "support/counting.rs"]
mod counting;
#[path = "c_abi/instance.rs"]
mod instance;
#[path = "c_abi/site.rs"]
mod site;

use plant_fmu::Backend;
use teleop_sim::plant::Side;

/// The tests of a site model on either backend: `$model` with `$n` joints, the runs
/// `$cases` (the first one also measures the heap use), on `$backend`.
macro_rules! site_fmu {
    ($name:ident: $model:ty, $n:literal, $cases:expr, $backend:expr) => {
        mod $name {
            use super::*;

            #[test]
            fn the_c_abi_equals_the_native_site_bit_for_bit() {
                site::equals_the_native_site::<$model, $n, _>($cases);
            }

            #[test]
            fn the_step_path_allocates_as_its_backend_must() {
                let first = $cases.into_iter().next().unwrap();
                site::allocations_on_the_step_path::<$model, $n, _>(first, $backend);
            }
        }
    };
}

/// The tests of a rapier site model: those of [`site_fmu!`] and rapier's FMU states,
/// directional derivatives and unsupported serialization; `$case` the rigid-wall run.
macro_rules! rapier_site_fmu {
    ($name:ident: $model:ty, $n:literal, $case:expr) => {
        mod $name {
            use super::*;

            site_fmu!(common: $model, $n, vec![$case], Backend::Rapier);

            #[test]
            fn a_restored_fmu_state_gives_a_bit_identical_future() {
                site::a_restored_state_gives_a_bit_identical_future::<$model, $n, _>($case);
            }

            #[test]
            fn directional_derivatives_are_the_affine_response_then_zero() {
                site::directional_derivatives_are_the_affine_response_then_zero::<$model, $n, _>(
                    $case,
                );
            }

            #[test]
            fn an_unsupported_deserialize_with_a_null_buffer_changes_no_state() {
                site::an_unsupported_deserialize_changes_no_state::<$model>();
            }
        }
    };
}

site_fmu!(two_link_master: plant_fmu::MasterSiteModel, 2, cases::analytic_two_link(Side::Master), Backend::Analytic);
site_fmu!(two_link_slave: plant_fmu::SlaveSiteModel, 2, cases::analytic_two_link(Side::Slave), Backend::Analytic);
site_fmu!(three_link_master: plant_fmu::MasterSite3LinkModel, 3, cases::analytic_three_link(Side::Master), Backend::Analytic);
site_fmu!(three_link_slave: plant_fmu::SlaveSite3LinkModel, 3, cases::analytic_three_link(Side::Slave), Backend::Analytic);
rapier_site_fmu!(two_link_master_rapier: plant_fmu::MasterSiteRapierModel, 2, cases::rapier_two_link(Side::Master));
rapier_site_fmu!(two_link_slave_rapier: plant_fmu::SlaveSiteRapierModel, 2, cases::rapier_two_link(Side::Slave));
rapier_site_fmu!(three_link_master_rapier: plant_fmu::MasterSiteRapier3LinkModel, 3, cases::rapier_three_link(Side::Master));
rapier_site_fmu!(three_link_slave_rapier: plant_fmu::SlaveSiteRapier3LinkModel, 3, cases::rapier_three_link(Side::Slave));

/// The tests of the controller model of the arm family `$family` with `$n` joints.
macro_rules! controller_fmu {
    ($name:ident: $n:literal, $family:ty) => {
        mod $name {
            #[test]
            fn the_step_path_and_every_accessor_allocate_nothing() {
                super::controller::the_step_path_and_every_accessor_allocate_nothing::<$n, $family>(
                );
            }
        }
    };
}

controller_fmu!(two_link_controller: 2, controller_fmu::TwoLink);
controller_fmu!(three_link_controller: 3, controller_fmu::ThreeLink);
