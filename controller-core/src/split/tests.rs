use super::*;
use crate::controller::{ControllerState, DobController};
use crate::filter::FilterForm;
use crate::two_link::{TwoLinkArm, TwoLinkParams};
use nalgebra::Vector2;

fn arm(m1: f64, m2: f64, l1: f64, l2: f64) -> TwoLinkArm {
    TwoLinkArm::new(TwoLinkParams { m1, m2, l1, l2 }, 9.81)
}

fn config(
    switches: Switches,
    filters: FilterCutoffs,
) -> ControllerConfig<2, TwoLinkArm, TwoLinkArm> {
    let mut gains = Gains::paper();
    // Unequal sides, so that a side using the other's gain would show.
    gains.kmv *= 1.3;
    gains.ksp *= 0.7;
    gains.cmf *= 1.5;
    gains.ls *= 0.6;
    ControllerConfig {
        master: arm(2.82, 2.36, 0.62, 0.56),
        slave: arm(1.16, 1.29, 0.38, 0.52),
        gains,
        switches,
        filters,
    }
}

/// A smooth, non-repeating measurement sequence away from the singular poses.
fn measurement(k: usize, phase: f64) -> Measurement<2> {
    let t = k as f64 * 1e-3 + phase;
    let v = |a: f64, b: f64| Vector2::new((a * t).sin(), (b * t + phase).cos());
    Measurement {
        q: Vector2::new(0.4 + 0.3 * (0.7 * t).sin(), 1.9 + 0.4 * (1.1 * t).cos()),
        qd: v(0.7, 1.1) * 0.5,
        x: v(0.9, 1.3) * 0.4,
        xd: v(2.0, 2.5),
        xdd: v(5.0, 7.0) * 8.0,
        force: v(3.0, 4.0) * 20.0,
    }
}

fn every_configuration() -> Vec<(Switches, FilterCutoffs)> {
    let mut out = Vec::new();
    for observer in [true, false] {
        for acceleration_terms in [true, false] {
            for filters in [
                FilterCutoffs::default(),
                FilterCutoffs {
                    acceleration_hz: Some(20.0),
                    force_hz: Some(35.0),
                    form: FilterForm::ZohState,
                },
                FilterCutoffs {
                    acceleration_hz: Some(20.0),
                    force_hz: None,
                    form: FilterForm::Digital { period: 1e-3 },
                },
                FilterCutoffs {
                    acceleration_hz: Some(50.0),
                    force_hz: Some(20.0),
                    form: FilterForm::Digital { period: 1e-3 },
                },
            ] {
                let switches = Switches {
                    observer,
                    acceleration_terms,
                };
                out.push((switches, filters));
            }
        }
    }
    out
}

/// The pair with the other side's message of the same instant equals the centralised
/// controller bit for bit: commands, torques, estimates, errors, the next states and the
/// feedthrough composed over the channel, over 3,000 steps in every configuration.
#[test]
fn the_pair_over_a_zero_delay_channel_is_the_centralised_controller_bit_for_bit() {
    for (switches, filters) in every_configuration() {
        let config = config(switches, filters);
        let central = DobController::new(config).unwrap();
        let (master, slave) = split(config).unwrap();
        let (m0, s0) = (measurement(0, 0.0), measurement(0, 0.8));
        let mut st = ControllerState::initial(&m0, &s0);
        let mut sm = SideState::initial(&m0);
        let mut ss = SideState::initial(&s0);
        for k in 0..3000 {
            let (m, s) = (measurement(k, 0.0), measurement(k, 0.8));
            let ev = central.evaluate(&st, &m, &s).unwrap();
            let to_slave = master.message(&sm, &m);
            let to_master = slave.message(&ss, &s);
            let em = master.evaluate(&sm, &m, &to_master).unwrap();
            let es = slave.evaluate(&ss, &s, &to_slave).unwrap();
            let o = &ev.output;
            let ctx = format!("{switches:?} {filters:?} step {k}");
            assert_eq!((em.f, es.f), (o.fm, o.fs), "{ctx}");
            assert_eq!((em.tau, es.tau), (o.tau_m, o.tau_s), "{ctx}");
            assert_eq!((em.dhat, es.dhat), (o.dhat_m, o.dhat_s), "{ctx}");
            for e in [&em.dx, &es.dx] {
                assert_eq!(e, &o.dx, "{ctx}");
            }
            assert_eq!((em.dxd, es.dxd, em.df, es.df), (o.dxd, o.dxd, o.df, o.df));
            assert_eq!((em.sent, es.sent), (to_slave, to_master), "{ctx}");
            assert_eq!(
                (central.psi(&ev).0, central.psi(&ev).1),
                (master.psi(&em), slave.psi(&es))
            );
            let ft = central.feedthrough(&ev);
            let (fm, fs) = (master.feedthrough(&em), slave.feedthrough(&es));
            assert_eq!(ft.fm_fh, fm.own_force, "{ctx}");
            assert_eq!(ft.fm_acc_s, fm.received_acc * fs.sent_acc, "{ctx}");
            assert_eq!(ft.fm_fe, fm.received_force * fs.sent_force, "{ctx}");
            assert_eq!(ft.fs_fe, fs.own_force, "{ctx}");
            assert_eq!(ft.fs_acc_m, fs.received_acc * fm.sent_acc, "{ctx}");
            assert_eq!(ft.fs_fh, fs.received_force * fm.sent_force, "{ctx}");
            if let FilterForm::ZohState = filters.form {
                let rate = central.state_derivative(&st, &m, &s, &ev).unwrap();
                let rm = master.state_derivative(&sm, &m, &em).unwrap();
                let rs = slave.state_derivative(&ss, &s, &es).unwrap();
                assert_eq!(
                    (rate.dhat_m, rate.acc_m, rate.fh),
                    (rm.dhat, rm.acc, rm.force)
                );
                assert_eq!(
                    (rate.dhat_s, rate.acc_s, rate.fe),
                    (rs.dhat, rs.acc, rs.force)
                );
            }
            // The zoh_state form takes any step: vary it (cached and fresh constants).
            let h = match filters.form {
                FilterForm::ZohState if k % 7 == 3 => 1.7e-3,
                _ => 1e-3,
            };
            st = central.advance(&st, &m, &s, &ev, h).unwrap();
            sm = master.advance(&sm, &m, &em, h).unwrap();
            ss = slave.advance(&ss, &s, &es, h).unwrap();
            assert_eq!(
                (st.dhat_m, st.acc_m, st.fh),
                (sm.dhat, sm.acc, sm.force),
                "{ctx}"
            );
            assert_eq!(
                (st.dhat_s, st.acc_s, st.fe),
                (ss.dhat, ss.acc, ss.force),
                "{ctx}"
            );
        }
        // The observers moved, so the comparison covered the estimates, not only zeros.
        assert!(switches.observer == (sm.dhat.norm() > 1e-3));
    }
}

/// A message carries what the other side needs: the master's law reads the slave's position,
/// velocity, acceleration and force only through the message. Changing the slave's joint
/// state (which the message does not carry) leaves the master's command unchanged; changing a
/// message signal changes it by the derivative [`SideFeedthrough`] gives.
#[test]
fn a_side_reads_the_other_only_through_its_message() {
    let (switches, filters) = (Switches::default(), FilterCutoffs::default());
    let (master, slave) = split(config(switches, filters)).unwrap();
    let (m, s) = (measurement(5, 0.0), measurement(9, 0.8));
    let (sm, ss) = (SideState::initial(&m), SideState::initial(&s));
    let to_master = slave.message(&ss, &s);
    let base = master.evaluate(&sm, &m, &to_master).unwrap();
    let mut other = s;
    other.q[0] += 0.2;
    other.qd[1] -= 0.5;
    let moved = master
        .evaluate(&sm, &m, &slave.message(&ss, &other))
        .unwrap();
    assert_eq!(moved.f, base.f);
    // fm is affine in the received force with slope −M̂xm Cmf: a unit change in fe[0] moves fm
    // by the first column (round-off of O(100 N) commands: 1e-12 relative).
    let mut bumped = to_master;
    bumped.signals.force[0] += 1.0;
    let ev = master.evaluate(&sm, &m, &bumped).unwrap();
    let slope = master
        .feedthrough(&base)
        .received_force
        .column(0)
        .into_owned();
    assert!((ev.f - base.f - slope).norm() < 1e-12 * base.f.norm().max(1.0));
    let expect = -(base.nominal.mx * config(switches, filters).gains.cmf).column(0);
    assert!((slope - expect).norm() < 1e-14 * expect.norm());
}

#[test]
fn non_finite_inputs_are_named_by_side_and_signal() {
    let (master, slave) = split(config(Switches::default(), FilterCutoffs::default())).unwrap();
    let (m, s) = (measurement(1, 0.0), measurement(1, 0.8));
    let (sm, ss) = (SideState::initial(&m), SideState::initial(&s));
    let mut to_slave = master.message(&sm, &m);
    to_slave.signals.acc[1] = f64::NAN;
    assert_eq!(
        slave.evaluate(&ss, &s, &to_slave).unwrap_err(),
        ControllerError::NonFiniteMessage {
            from: "master",
            signal: "acc"
        }
    );
    let mut bad = m;
    bad.qd[0] = f64::INFINITY;
    assert_eq!(
        master
            .evaluate(&sm, &bad, &slave.message(&ss, &s))
            .unwrap_err(),
        ControllerError::NonFinite {
            side: "master",
            signal: "qd"
        }
    );
    let mut singular = s;
    singular.q[1] = 0.0;
    assert!(matches!(
        slave.evaluate(&ss, &singular, &master.message(&sm, &m)),
        Err(ControllerError::Slave(crate::ArmError::Singular { .. }))
    ));
    let ev = master.evaluate(&sm, &m, &slave.message(&ss, &s)).unwrap();
    assert_eq!(
        master.advance(&sm, &m, &ev, -1.0).unwrap_err(),
        ControllerError::StepSize(-1.0)
    );
    let msg = ControllerError::NonFiniteMessage {
        from: "slave",
        signal: "force",
    }
    .to_string();
    assert_eq!(msg, "non-finite force in the message from the slave");
}

#[test]
fn a_side_with_invalid_settings_is_refused_like_the_centralised_controller() {
    let mut c = config(Switches::default(), FilterCutoffs::default());
    c.filters.force_hz = Some(-3.0);
    assert_eq!(
        split(c).unwrap_err(),
        ControllerError::Filter {
            name: "force_hz",
            value: -3.0
        }
    );
    let mut c = config(Switches::default(), FilterCutoffs::default());
    c.gains.csf = Matrix::zeros();
    assert!(matches!(split(c), Err(ControllerError::Gains(_))));
}
