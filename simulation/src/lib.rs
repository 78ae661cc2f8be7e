//! Closed-loop simulation of the DOB 4-channel teleoperation system.
//!
//! - [`family`]: the arm families (two-link, three-link): everything a family decides, once;
//! - [`plant`]: the plant interface every plant implements, and the plant's specification;
//! - [`arm_model`]: the true arm models for any number of joints (two-link closed form,
//!   planar link lists);
//! - [`analytic_plant`]: the arms' analytic equations of motion (RK4 or the stiff W-method);
//! - [`site`]: the site abstraction — one arm with its hand (master) or environment (slave),
//!   typed command and outputs, its own integrator and internal step, the affine response of
//!   its outputs to its command, snapshots — and [`site::SitePair`], two sites as a plant;
//! - [`analytic_site`]: the analytic site (RK4 or the W-method);
//! - [`arm_site`]: one arm with its hand or environment as an ODE under a held command (the
//!   arithmetic both the analytic plant and the analytic site step with);
//! - [`integrator`]: the integrator choice and the ROS34PW2 Rosenbrock–W method;
//! - [`cosim`]: the co-simulation master (controller and two sites; sampled, Jacobi and
//!   exact couplings);
//! - [`delay_stability`]: the critical round-trip delay, predicted from the linearised loop
//!   and found in simulation;
//! - [`friction`]: the paper's Stribeck joint friction;
//! - [`channel`]: one direction of a network link (delay, jitter, order, loss, rate);
//! - [`network`]: the split controller's two sides with a channel each way, as one sampled
//!   controller;
//! - [`random`]: counter-based random draws (the channel's and the sweeps');
//! - [`grid`]: the limits on a run's time grid (integration steps, recorded samples);
//! - [`interaction`]: the human hand, the environment (spring–damper or walls) and exogenous
//!   forces;
//! - [`text_file`]: reading the files a user names (regular files, bounded).
#![forbid(unsafe_code)]

pub mod analytic_plant;
pub mod analytic_site;
pub mod arm_model;
pub mod arm_site;
pub mod channel;
pub mod closed_loop;
pub mod cosim;
pub mod delay_stability;
pub mod family;
pub mod friction;
pub mod grid;
pub mod integrator;
pub mod interaction;
pub mod network;
pub mod plant;
pub mod random;
pub mod record;
pub mod run;
pub mod scenario;
pub mod site;
pub mod summary;
pub mod text_file;
