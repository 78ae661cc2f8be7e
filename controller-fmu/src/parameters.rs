//! Every parameter of the controller FMU, typed, and the controller they define.

use crate::binding::{Binding, FilterId, Side, SwitchId};
use teleop_core::{
    ControllerConfig, ControllerError, DobController, FilterCutoffs, Gains, Switches, TwoLinkArm,
    TwoLinkParams,
};

/// The controller the FMU runs: two nominal two-link arms.
pub type Controller = DobController<2, TwoLinkArm, TwoLinkArm>;

/// Every parameter of the FMU.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Parameters {
    /// Gains of (8)–(10) and (18)–(19).
    pub gains: Gains<2>,
    /// Nominal master model (hatted parameters).
    pub master_nominal: TwoLinkParams,
    /// Nominal slave model.
    pub slave_nominal: TwoLinkParams,
    /// Gravity of both nominal models (m/s²).
    pub gravity: f64,
    /// Smallest `|sin q2|` accepted by both nominal models.
    pub singularity_tolerance: f64,
    /// Observer and acceleration-term switches.
    pub switches: Switches,
    /// Acceleration filter cutoff (Hz); `0` is off.
    pub acceleration_cutoff_hz: f64,
    /// Force filter cutoff (Hz); `0` is off.
    pub force_cutoff_hz: f64,
    /// The filters take the `digital` form (`filter.form = digital`), else `zoh_state`.
    pub digital_filters: bool,
    /// The digital form's sample period `filter.samplePeriod` (s).
    pub sample_period: f64,
    /// Theorem violations at initialization are a warning (`true`) or an error (`false`).
    pub violation_is_warning: bool,
}

/// Why the parameters do not define a controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BuildError {
    /// A nominal arm parameter is not positive and finite.
    Nominal {
        /// Which arm.
        side: Side,
        /// Which field.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// The controller refused the gains or filters.
    Controller(ControllerError),
}

impl Parameters {
    /// All-zero parameters, before the start values of the variable table are applied.
    pub fn zero() -> Self {
        let z = TwoLinkParams {
            m1: 0.0,
            m2: 0.0,
            l1: 0.0,
            l2: 0.0,
        };
        let zm = teleop_core::Matrix::<2>::zeros();
        Self {
            gains: Gains {
                kmv: zm,
                kmp: zm,
                ksv: zm,
                ksp: zm,
                cmf: zm,
                csf: zm,
                lm: zm,
                ls: zm,
                gamma: 0.0,
            },
            master_nominal: z,
            slave_nominal: z,
            gravity: 0.0,
            singularity_tolerance: 0.0,
            switches: Switches::default(),
            acceleration_cutoff_hz: 0.0,
            force_cutoff_hz: 0.0,
            digital_filters: false,
            sample_period: 0.0,
            violation_is_warning: false,
        }
    }

    /// The filter cutoffs, `0` meaning off (any other field of `FilterCutoffs` at its
    /// default).
    // Assigned field by field so that fields teleop-core may add keep their defaults.
    #[allow(clippy::field_reassign_with_default)]
    pub fn filters(&self) -> FilterCutoffs {
        let on = |v: f64| (v != 0.0).then_some(v);
        let mut f = FilterCutoffs::default();
        f.acceleration_hz = on(self.acceleration_cutoff_hz);
        f.force_hz = on(self.force_cutoff_hz);
        if self.digital_filters {
            f.form = teleop_core::FilterForm::Digital {
                period: self.sample_period,
            };
        }
        f
    }

    /// The nominal arm of `side`.
    pub fn arm(&self, side: Side) -> TwoLinkArm {
        let params = match side {
            Side::Master => self.master_nominal,
            Side::Slave => self.slave_nominal,
        };
        TwoLinkArm {
            params,
            gravity: self.gravity,
            singularity_tolerance: self.singularity_tolerance,
        }
    }

    /// Builds the controller these parameters define.
    pub fn build(&self) -> Result<Controller, BuildError> {
        for side in Side::ALL {
            self.arm(side)
                .params
                .validate()
                .map_err(|(field, value)| BuildError::Nominal { side, field, value })?;
        }
        DobController::new(ControllerConfig {
            master: self.arm(Side::Master),
            slave: self.arm(Side::Slave),
            gains: self.gains,
            switches: self.switches,
            filters: self.filters(),
        })
        .map_err(BuildError::Controller)
    }

    fn nominal_mut(&mut self, side: Side) -> &mut TwoLinkParams {
        match side {
            Side::Master => &mut self.master_nominal,
            Side::Slave => &mut self.slave_nominal,
        }
    }

    /// The Real parameter field a binding names (`None` for inputs, outputs, calculated
    /// parameters and Booleans).
    pub fn real_mut(&mut self, binding: Binding) -> Option<&mut f64> {
        Some(match binding {
            Binding::Gain { gain, row, col } => &mut gain.matrix_mut(&mut self.gains)[(row, col)],
            Binding::Gamma => &mut self.gains.gamma,
            Binding::Nominal { side, param } => param.value_mut(self.nominal_mut(side)),
            Binding::Gravity => &mut self.gravity,
            Binding::SingularityTolerance => &mut self.singularity_tolerance,
            Binding::FilterCutoff(FilterId::Acceleration) => &mut self.acceleration_cutoff_hz,
            Binding::FilterCutoff(FilterId::Force) => &mut self.force_cutoff_hz,
            Binding::FilterPeriod => &mut self.sample_period,
            Binding::FilterForm
            | Binding::Input { .. }
            | Binding::Output { .. }
            | Binding::Switch(_)
            | Binding::Calculated(_) => return None,
        })
    }

    /// The value of a Real parameter binding (`None` if it is not one).
    pub fn real(&self, binding: Binding) -> Option<f64> {
        let mut copy = *self;
        copy.real_mut(binding).map(|v| *v)
    }

    /// The Boolean switch a binding names.
    pub fn switch_mut(&mut self, id: SwitchId) -> &mut bool {
        match id {
            SwitchId::ObserverEnabled => &mut self.switches.observer,
            SwitchId::AccelerationTerms => &mut self.switches.acceleration_terms,
            SwitchId::ViolationIsWarning => &mut self.violation_is_warning,
        }
    }
}
