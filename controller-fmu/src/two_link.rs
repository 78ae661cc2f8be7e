//! The two-link family: the paper's Section IV arms (point masses at the link ends), FMU
//! `dob_teleop` with the nominal parameters `m1, m2, l1, l2` of each arm.

use crate::binding::{NominalParam, Side};
use crate::defaults;
use crate::family::ArmFamily;
use crate::table::{TABLE, Table};
use teleop_core::{Gains, TwoLinkArm, TwoLinkParams, Vector};

/// The two-link family (`DobController<2, TwoLinkArm, TwoLinkArm>`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TwoLink;

impl ArmFamily<2> for TwoLink {
    type Arm = TwoLinkArm;
    type Params = TwoLinkParams;

    const NAME: &'static str = "two_link";
    const MODEL_NAME: &'static str = "DobTeleoperationController";
    const IDENTIFIER_SUFFIX: &'static str = "";
    const DESCRIPTION: &'static str = "Disturbance-observer-based 4-channel bilateral \
        teleoperation controller for two planar two-link arms (master and slave): control \
        laws (4)-(5), disturbance observers (18)-(19), conditions of Theorems 1-2";
    const NOMINAL: &'static [NominalParam] = &NominalParam::ALL;

    fn table() -> &'static Table {
        &TABLE
    }

    fn nominal_meta(side: Side, param: NominalParam) -> (&'static str, String) {
        let (unit, what) = match param {
            NominalParam::M1 => ("kg", "link-1 point mass"),
            NominalParam::M2 => ("kg", "link-2 point mass"),
            NominalParam::L1 => ("m", "link-1 length"),
            NominalParam::L2 => ("m", "link-2 length"),
            NominalParam::Link { .. } => ("1", "(not a two-link parameter)"),
        };
        (unit, format!("Nominal {} {what}", side.as_str()))
    }

    fn nominal_min(_param: NominalParam) -> Option<f64> {
        // Inclusive bound of the physical domain; the model also rejects exactly 0.
        Some(0.0)
    }

    fn nominal_default(side: Side) -> TwoLinkParams {
        match side {
            Side::Master => defaults::NOMINAL_MASTER,
            Side::Slave => defaults::NOMINAL_SLAVE,
        }
    }

    fn zero_params() -> TwoLinkParams {
        TwoLinkParams {
            m1: 0.0,
            m2: 0.0,
            l1: 0.0,
            l2: 0.0,
        }
    }

    fn param_mut(params: &mut TwoLinkParams, param: NominalParam) -> Option<&mut f64> {
        Some(match param {
            NominalParam::M1 => &mut params.m1,
            NominalParam::M2 => &mut params.m2,
            NominalParam::L1 => &mut params.l1,
            NominalParam::L2 => &mut params.l2,
            NominalParam::Link { .. } => return None,
        })
    }

    fn validate(params: &TwoLinkParams) -> Result<(), (NominalParam, f64, &'static str)> {
        for p in NominalParam::ALL {
            let mut copy = *params;
            let v = Self::param_mut(&mut copy, p).map_or(f64::NAN, |v| *v);
            if !(v.is_finite() && v > 0.0) {
                return Err((p, v, "positive and finite"));
            }
        }
        Ok(())
    }

    fn arm(params: TwoLinkParams, gravity: f64, singularity_tolerance: f64) -> TwoLinkArm {
        let mut arm = TwoLinkArm::new(params, gravity);
        arm.singularity_tolerance = singularity_tolerance;
        arm
    }

    fn default_gains() -> Gains<2> {
        Gains::paper()
    }

    fn initial_q(side: Side) -> [f64; 2] {
        match side {
            Side::Master => defaults::INITIAL_Q_MASTER,
            Side::Slave => defaults::INITIAL_Q_SLAVE,
        }
    }

    fn initial_x(side: Side) -> [f64; 2] {
        defaults::initial_x(side)
    }

    fn is_angle(_index: usize) -> bool {
        false
    }

    fn length_scale(q: &Vector<2>) -> f64 {
        1.0f64.min(q[1].sin().abs())
    }
}
