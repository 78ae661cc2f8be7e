//! Every parameter of the controller FMU, typed, and the controller they define.

use crate::binding::{Binding, FilterId, Side, SwitchId};
use crate::family::TwoLink;
use teleop_core::{
    ControllerConfig, ControllerError, DobController, FilterCutoffs, Gains, Switches,
};
use teleop_sim::arm_model::{ArmParameters, ParameterName};
use teleop_sim::family::ArmFamily;

/// The controller an FMU of family `F` runs: two nominal arms of the family.
pub type ControllerOf<const N: usize, F> =
    DobController<N, <F as ArmFamily<N>>::Arm, <F as ArmFamily<N>>::Arm>;

/// The controller the two-link FMU runs: two nominal two-link arms.
pub type Controller = ControllerOf<2, TwoLink>;

/// Every parameter of an FMU of family `F` (default: the two-link FMU's).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Parameters<const N: usize, F: ArmFamily<N>> {
    /// Gains of (8)–(10) and (18)–(19).
    pub gains: Gains<N>,
    /// Nominal master model (hatted parameters).
    pub master_nominal: F::Params,
    /// Nominal slave model.
    pub slave_nominal: F::Params,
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
    /// A nominal arm parameter is out of its domain.
    Nominal {
        /// Which arm.
        side: Side,
        /// Which parameter.
        name: ParameterName,
        /// Its value.
        value: f64,
        /// What it must be (`positive and finite`, ...).
        requirement: &'static str,
    },
    /// The controller refused the gains or filters.
    Controller(ControllerError),
}

impl<const N: usize, F: ArmFamily<N>> Parameters<N, F> {
    /// All-zero parameters, before the start values of the variable table are applied.
    pub fn zero() -> Self {
        let z = F::Params::zero();
        let zm = teleop_core::Matrix::<N>::zeros();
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

    /// The nominal parameters of `side`.
    pub fn nominal(&self, side: Side) -> &F::Params {
        match side {
            Side::Master => &self.master_nominal,
            Side::Slave => &self.slave_nominal,
        }
    }

    /// The nominal arm of `side`.
    pub fn arm(&self, side: Side) -> F::Arm {
        self.nominal(side)
            .nominal_model(self.gravity, self.singularity_tolerance)
    }

    /// Builds the controller these parameters define.
    pub fn build(&self) -> Result<ControllerOf<N, F>, BuildError> {
        for side in Side::ALL {
            self.nominal(side)
                .validate()
                .map_err(|e| BuildError::Nominal {
                    side,
                    name: e.name,
                    value: e.value,
                    requirement: e.requirement,
                })?;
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

    fn nominal_mut(&mut self, side: Side) -> &mut F::Params {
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
            Binding::Nominal { side, index } => self.nominal_mut(side).value_mut(index)?,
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
