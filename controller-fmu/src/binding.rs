//! What each variable of the controller FMU means: its [`Binding`] to a field of
//! `teleop_core`'s types (`Measurement`, `Output`, `Gains`, the nominal arm's parameters, ...).
//!
//! The layer (`fmi2-export`) knows only the FMI attributes; the model matches on a
//! variable's binding to read or write the field. All indices are 0-based (the variable
//! names use 1-based FMI array indices), so nothing here assumes a number of joints.

use teleop_core::{Gains, Matrix};

/// Master or slave: the simulation's [`teleop_sim::plant::Side`].
pub use teleop_sim::plant::Side;

/// A measured signal of `teleop_core::Measurement`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum InputSignal {
    /// `Measurement::q`, joint positions (rad).
    Q,
    /// `Measurement::qd`, joint velocities (rad/s).
    Qd,
    /// `Measurement::x`, end-effector position (m).
    X,
    /// `Measurement::xd`, end-effector velocity (m/s).
    Xd,
    /// `Measurement::xdd`, end-effector acceleration (m/s²).
    Xdd,
    /// `Measurement::force`: `fh` on the master, `fe` on the slave (N).
    Force,
}

impl InputSignal {
    /// Every signal, in the order of the value references.
    pub const ALL: [InputSignal; 6] = [
        InputSignal::Q,
        InputSignal::Qd,
        InputSignal::X,
        InputSignal::Xd,
        InputSignal::Xdd,
        InputSignal::Force,
    ];
}

/// A field of `teleop_core::Output`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum OutputSignal {
    /// `Output::fm`, master Cartesian command (4) (N).
    Fm,
    /// `Output::tau_m`, master joint torques `Ĵmᵀ fm` (N·m).
    TauM,
    /// `Output::dhat_m`, master disturbance estimate of (18) (N).
    DhatM,
    /// `Output::fs`, slave Cartesian command (5) (N).
    Fs,
    /// `Output::tau_s`, slave joint torques `Ĵsᵀ fs` (N·m).
    TauS,
    /// `Output::dhat_s`, slave disturbance estimate of (19) (N).
    DhatS,
    /// `Output::dx`, `xm − xs` (m).
    Dx,
    /// `Output::dxd`, `x'm − x's` (m/s).
    Dxd,
    /// `Output::df`, `fh − fe` of the signals the law uses (N).
    Df,
}

impl OutputSignal {
    /// Every output, in the order of the value references.
    pub const ALL: [OutputSignal; 9] = [
        OutputSignal::Fm,
        OutputSignal::TauM,
        OutputSignal::DhatM,
        OutputSignal::Fs,
        OutputSignal::TauS,
        OutputSignal::DhatS,
        OutputSignal::Dx,
        OutputSignal::Dxd,
        OutputSignal::Df,
    ];

    /// The outputs a host reads each step to actuate and monitor the arms, in the order of
    /// the value references: per side the command, its joint torques and the disturbance
    /// estimate (the tracking errors are left out).
    pub const COMMANDS: &'static [OutputSignal] = Self::ALL.split_at(6).0;

    /// The field of `output` this signal names.
    pub fn value<const N: usize>(self, output: &teleop_core::Output<N>) -> &teleop_core::Vector<N> {
        match self {
            Self::Fm => &output.fm,
            Self::TauM => &output.tau_m,
            Self::DhatM => &output.dhat_m,
            Self::Fs => &output.fs,
            Self::TauS => &output.tau_s,
            Self::DhatS => &output.dhat_s,
            Self::Dx => &output.dx,
            Self::Dxd => &output.dxd,
            Self::Df => &output.df,
        }
    }
}

/// One gain matrix of `teleop_core::Gains`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum GainId {
    /// `Kmv` of (8).
    Kmv,
    /// `Kmp` of (8).
    Kmp,
    /// `Ksv` of (8).
    Ksv,
    /// `Ksp` of (8).
    Ksp,
    /// `Cmf` of (9).
    Cmf,
    /// `Csf` of (9).
    Csf,
    /// `Lm` of (18).
    Lm,
    /// `Ls` of (19).
    Ls,
}

impl GainId {
    /// Every gain, in the order of `Gains::matrices` and of the value references.
    pub const ALL: [GainId; 8] = [
        GainId::Kmv,
        GainId::Kmp,
        GainId::Ksv,
        GainId::Ksp,
        GainId::Cmf,
        GainId::Csf,
        GainId::Lm,
        GainId::Ls,
    ];

    /// The paper's symbol, as used in the variable name `gains.<name>[i,j]`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Kmv => "Kmv",
            Self::Kmp => "Kmp",
            Self::Ksv => "Ksv",
            Self::Ksp => "Ksp",
            Self::Cmf => "Cmf",
            Self::Csf => "Csf",
            Self::Lm => "Lm",
            Self::Ls => "Ls",
        }
    }

    /// The matrix of `gains` this id names.
    pub fn matrix<const N: usize>(self, gains: &Gains<N>) -> &Matrix<N> {
        match self {
            Self::Kmv => &gains.kmv,
            Self::Kmp => &gains.kmp,
            Self::Ksv => &gains.ksv,
            Self::Ksp => &gains.ksp,
            Self::Cmf => &gains.cmf,
            Self::Csf => &gains.csf,
            Self::Lm => &gains.lm,
            Self::Ls => &gains.ls,
        }
    }

    /// Mutable counterpart of [`GainId::matrix`].
    pub fn matrix_mut<const N: usize>(self, gains: &mut Gains<N>) -> &mut Matrix<N> {
        match self {
            Self::Kmv => &mut gains.kmv,
            Self::Kmp => &mut gains.kmp,
            Self::Ksv => &mut gains.ksv,
            Self::Ksp => &mut gains.ksp,
            Self::Cmf => &mut gains.cmf,
            Self::Csf => &mut gains.csf,
            Self::Lm => &mut gains.lm,
            Self::Ls => &mut gains.ls,
        }
    }
}

/// A Boolean switch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SwitchId {
    /// `Switches::observer`: use the disturbance observers (tunable).
    ObserverEnabled,
    /// `Switches::acceleration_terms`: keep the `s² I` terms of (10) (tunable, Remark 2).
    AccelerationTerms,
    /// Whether gains violating Theorems 1–2 are reported as a warning (`true`) or refused
    /// with an error (`false`) when the FMU is initialised (fixed).
    ViolationIsWarning,
}

/// A filter cutoff of `teleop_core::FilterCutoffs`; the FMU value `0` means `None` (off).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FilterId {
    /// `FilterCutoffs::acceleration_hz`.
    Acceleration,
    /// `FilterCutoffs::force_hz`.
    Force,
}

/// A quantity of `teleop_core::TheoremReport` (calculated parameters).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CalcId {
    /// Entry of `Kv` of (14) (0-based row, column).
    Kv {
        /// Row, 0-based.
        row: usize,
        /// Column, 0-based.
        col: usize,
    },
    /// Entry of `Kp` of (15) (0-based row, column).
    Kp {
        /// Row, 0-based.
        row: usize,
        /// Column, 0-based.
        col: usize,
    },
    /// `κ1` of Remark 4.
    Kappa1,
    /// `κ2` of Remark 4.
    Kappa2,
    /// `κ2 / κ1`, the exponential rate bound of Remark 4 (1/s).
    RateBound,
    /// `TheoremReport::all_hold` (Boolean).
    ConditionsHold,
}

/// What a variable means for the controller. The FMU matches on it to read or write fields;
/// all indices are 0-based (the variable names use 1-based FMI array indices).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Binding {
    /// Component `index` of a measured signal of `side`.
    Input {
        /// Which robot.
        side: Side,
        /// Which signal.
        signal: InputSignal,
        /// Component, 0-based.
        index: usize,
    },
    /// Component `index` of a field of `teleop_core::Output`.
    Output {
        /// Which field.
        signal: OutputSignal,
        /// Component, 0-based.
        index: usize,
    },
    /// Entry `(row, col)` of a gain matrix.
    Gain {
        /// Which matrix.
        gain: GainId,
        /// Row, 0-based.
        row: usize,
        /// Column, 0-based.
        col: usize,
    },
    /// `Gains::gamma` of (18)–(19).
    Gamma,
    /// A nominal model parameter of `side`: scalar parameter `index` of the family's
    /// parameters (`teleop_sim::arm_model::ArmParameters::parameter`).
    Nominal {
        /// Which robot.
        side: Side,
        /// Which parameter, 0-based.
        index: usize,
    },
    /// The gravity of both nominal models (m/s²).
    Gravity,
    /// The singularity tolerance of both nominal models.
    SingularityTolerance,
    /// A Boolean switch.
    Switch(SwitchId),
    /// A filter cutoff (Hz, `0` = off).
    FilterCutoff(FilterId),
    /// The filters' form (Enumeration `FilterForm`: 1 = `zoh_state`, 2 = `digital`).
    FilterForm,
    /// The digital form's sample period (s).
    FilterPeriod,
    /// A quantity derived from the gains.
    Calculated(CalcId),
}
