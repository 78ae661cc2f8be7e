//! Expected sequences are derived by hand or by formula, never from the channel's output:
//! the listed ones were computed with a separate implementation of the draws (SplitMix64 and
//! the key mixing of [`crate::random::uniforms`], written in Python, whose SplitMix64 is
//! checked against the published reference in `random`), the long ones by a brute-force
//! receiver that looks at every packet ever sent.

use super::*;

const H: f64 = 1e-3;

/// The values the receiver reads at ticks `0..n` when the sender hands over `k` at tick `k`
/// (`-1` is the initial value).
fn received(spec: &ChannelSpec, n: i64) -> Vec<i64> {
    let mut c = Channel::new(spec, H, 0, -1i64).unwrap();
    (0..n).map(|k| c.send(k as u64, k)).collect()
}

fn spec(delay: f64) -> ChannelSpec {
    ChannelSpec {
        delay,
        ..ChannelSpec::default()
    }
}

#[test]
fn a_constant_delay_shifts_by_whole_ticks_rounded_up() {
    // d ticks: the receiver reads k − d from tick d on, the initial value before.
    let shifted = |d: i64| {
        (0..20)
            .map(|k| if k < d { -1 } else { k - d })
            .collect::<Vec<_>>()
    };
    assert_eq!(received(&spec(0.0), 20), shifted(0));
    assert_eq!(received(&spec(3e-3), 20), shifted(3));
    // 2.5 ms is first seen at the tick after it arrives, 3 ms after it was sent.
    assert_eq!(received(&spec(2.5e-3), 20), shifted(3));
    assert_eq!(received(&spec(1e-4), 20), shifted(1));
    // 0.1 ms, 0.2 ms, …: a delay that is a whole number of ticks up to round-off.
    assert_eq!(received(&spec(0.1 + 0.2 - 0.3 + 7e-3), 20), shifted(7));
}

#[test]
fn a_slower_link_sends_every_period_and_the_receiver_holds_in_between() {
    // Packets at ticks 0, 2, 4, … arrive one tick later: 0 is read at ticks 1–2, 2 at 3–4, …
    let s = ChannelSpec {
        delay: 1e-3,
        period: Some(2e-3),
        ..ChannelSpec::default()
    };
    let expect: Vec<i64> = (0..12)
        .map(|k| if k == 0 { -1 } else { 2 * ((k - 1) / 2) })
        .collect();
    assert_eq!(received(&s, 12), expect);
    // Without delay the odd ticks hold the even tick's value.
    let s = ChannelSpec {
        period: Some(3e-3),
        ..ChannelSpec::default()
    };
    assert_eq!(received(&s, 7), vec![0, 0, 0, 3, 3, 3, 6]);
}

/// seed 7, delay 1 ms, uniform jitter on [0, 4 ms): the jitter draws u_j are 0.8708, 0.0583,
/// 0.6754, 0.1555, 0.1811, 0.2702, 0.4359, 0.8113, 0.0339, 0.0805, so packet j (sent at tick
/// j) arrives at tick j + ⌈1 + 4 u_j⌉: 5, 3, 6, 5, 6, 8, 9, 12, 10, 11.
fn jittered(order: Order) -> ChannelSpec {
    ChannelSpec {
        delay: 1e-3,
        jitter: Jitter::Uniform { max: 4e-3 },
        order,
        seed: 7,
        ..ChannelSpec::default()
    }
}

#[test]
fn jitter_lets_packets_overtake_unless_kept_in_order() {
    // Out of order: at tick 3 packet 1; at 5 packets 0 and 3 together (3, the later, is kept);
    // 6: 2 and 4 (4); 8: 5; 9: 6; 10: 8; 11: 9; 12: the stale packet 7 replaces 9.
    assert_eq!(
        received(&jittered(Order::OutOfOrder), 13),
        vec![-1, -1, -1, 1, 1, 3, 4, 4, 5, 6, 8, 9, 7]
    );
    // In order the arrivals become 5, 5, 6, 6, 6, 8, 9, 12, 12, 12: packet 1 waits for 0,
    // 8 and 9 for 7.
    assert_eq!(
        received(&jittered(Order::InOrder), 13),
        vec![-1, -1, -1, -1, -1, 1, 4, 4, 5, 6, 6, 6, 9]
    );
}

/// The arrival tick of packet `j` (sent at tick `j`) by the formula.
fn arrival(s: &ChannelSpec, j: u64, stream: u64) -> u64 {
    let (u, _) = uniforms(s.seed, j, 2 * stream);
    let jitter = match s.jitter {
        Jitter::None => 0.0,
        Jitter::Uniform { max } => max * u,
        Jitter::Exponential { mean } => -mean * (1.0 - u).ln(),
    };
    j + ((s.delay + jitter) / H - 1e-9).ceil() as u64
}

/// Brute force: at each tick, the packet with the latest (arrival, sequence) among all
/// packets sent so far that have arrived (no queue, no incremental state).
fn brute_force(arrivals: &[u64], lost: &[bool], n: usize) -> Vec<i64> {
    (0..n as u64)
        .map(|k| {
            (0..=k.min(arrivals.len() as u64 - 1))
                .filter(|&j| !lost[j as usize] && arrivals[j as usize] <= k)
                .max_by_key(|&j| (arrivals[j as usize], j))
                .map_or(-1, |j| j as i64)
        })
        .collect()
}

#[test]
fn long_jittered_sequences_equal_a_brute_force_receiver() {
    let n = 3000;
    for (jitter, order, stream) in [
        (Jitter::Uniform { max: 7.5e-3 }, Order::OutOfOrder, 0),
        (Jitter::Uniform { max: 7.5e-3 }, Order::InOrder, 1),
        (Jitter::Exponential { mean: 2e-3 }, Order::OutOfOrder, 1),
        (Jitter::Exponential { mean: 2e-3 }, Order::InOrder, 0),
    ] {
        let s = ChannelSpec {
            delay: 2e-3,
            jitter,
            order,
            seed: 99,
            ..ChannelSpec::default()
        };
        let mut arrivals: Vec<u64> = (0..n as u64).map(|j| arrival(&s, j, stream)).collect();
        if order == Order::InOrder {
            for j in 1..n {
                arrivals[j] = arrivals[j].max(arrivals[j - 1]);
            }
        }
        let expect = brute_force(&arrivals, &vec![false; n], n);
        let mut c = Channel::new(&s, H, stream, -1i64).unwrap();
        let got: Vec<i64> = (0..n as i64).map(|k| c.send(k as u64, k)).collect();
        assert_eq!(got, expect, "{jitter:?} {order:?}");
    }
}

#[test]
fn independent_loss_holds_the_last_value() {
    // seed 11, p = 0.3: the loss draws are 0.0053, 0.356, 0.0697, 0.9597, 0.5271, 0.1969,
    // 0.8978, 0.5751, 0.1108, 0.7567, 0.664, 0.2911, 0.403, 0.5663, 0.7841, 0.4154, so packets
    // 0, 2, 5, 8, 11 are lost and the receiver holds the one before.
    let s = ChannelSpec {
        loss: Loss::Independent { probability: 0.3 },
        seed: 11,
        ..ChannelSpec::default()
    };
    assert_eq!(
        received(&s, 16),
        vec![-1, 1, 1, 3, 4, 4, 6, 7, 7, 9, 10, 10, 12, 13, 14, 15]
    );
    // Every packet lost: the initial value forever.
    let all = ChannelSpec {
        loss: Loss::Independent { probability: 1.0 },
        ..ChannelSpec::default()
    };
    assert!(received(&all, 50).iter().all(|&v| v == -1));
    // 200,000 packets: the loss fraction is 0.3 within 4.5 standard deviations,
    // 4.5 sqrt(0.3 · 0.7 / n) = 0.0046.
    let n = 200_000;
    let mut c = Channel::new(&s, H, 0, -1i64).unwrap();
    let mut held = 0usize;
    let mut last = -1;
    for k in 0..n {
        let v = c.send(k as u64, k);
        held += usize::from(v == last);
        last = v;
    }
    let rate = held as f64 / n as f64;
    assert!((rate - 0.3).abs() < 0.0046, "{rate}");
}

#[test]
fn gilbert_elliott_loss_comes_in_bursts_of_the_stated_length() {
    // seed 3, good → bad 0.3, bad → good 0.4, loss only in the bad state: the chain's draws
    // (0.249, 0.255, 0.001, 0.901, 0.171, 0.011, 0.051, 0.053, 0.37, 0.634, 0.666, 0.17,
    // 0.273, 0.998, 0.084, 0.456) put packets 0, 2, 3, 5, 7, 11, 14, 15 in the bad state.
    let s = ChannelSpec {
        loss: Loss::GilbertElliott {
            good_to_bad: 0.3,
            bad_to_good: 0.4,
            loss_good: 0.0,
            loss_bad: 1.0,
        },
        seed: 3,
        ..ChannelSpec::default()
    };
    assert_eq!(
        received(&s, 16),
        vec![-1, 1, 1, 1, 4, 4, 6, 6, 8, 9, 10, 10, 12, 13, 13, 13]
    );
    // Statistics over 400,000 packets with good → bad 0.02, bad → good 0.25: stationary loss
    // rate π_bad = 0.02 / 0.27 = 0.0741; a Markov chain's mean has variance
    // π_b π_g (1 + λ) / ((1 − λ) n), λ = 1 − 0.27, so σ = 1.05e-3 and 5σ = 0.0053. Bursts
    // are geometric with mean 1 / 0.25 = 4 (sd 3.46) and about n π_g 0.02 = 7400 of them:
    // 5 standard errors of the mean are 0.2.
    let s = ChannelSpec {
        loss: Loss::GilbertElliott {
            good_to_bad: 0.02,
            bad_to_good: 0.25,
            loss_good: 0.0,
            loss_bad: 1.0,
        },
        seed: 5,
        ..ChannelSpec::default()
    };
    let n = 400_000;
    let mut c = Channel::new(&s, H, 0, -1i64).unwrap();
    let (mut lost, mut bursts, mut run) = (0usize, Vec::new(), 0usize);
    let mut last = -1;
    for k in 0..n {
        let v = c.send(k as u64, k);
        if v == last {
            lost += 1;
            run += 1;
        } else if run > 0 {
            bursts.push(run);
            run = 0;
        }
        last = v;
    }
    let rate = lost as f64 / n as f64;
    assert!((rate - 0.02 / 0.27).abs() < 0.0053, "{rate}");
    let mean = bursts.iter().sum::<usize>() as f64 / bursts.len() as f64;
    assert!(
        (mean - 4.0).abs() < 0.2,
        "{mean} over {} bursts",
        bursts.len()
    );
}

#[test]
fn loss_and_jitter_together_equal_the_brute_force_receiver() {
    let n = 2000;
    let s = ChannelSpec {
        delay: 3e-3,
        jitter: Jitter::Exponential { mean: 1.5e-3 },
        order: Order::OutOfOrder,
        loss: Loss::Independent { probability: 0.2 },
        seed: 1234,
        ..ChannelSpec::default()
    };
    let arrivals: Vec<u64> = (0..n as u64).map(|j| arrival(&s, j, 0)).collect();
    let lost: Vec<bool> = (0..n as u64)
        .map(|j| uniforms(1234, j, 1).1 < 0.2)
        .collect();
    let mut c = Channel::new(&s, H, 0, -1i64).unwrap();
    let got: Vec<i64> = (0..n as i64).map(|k| c.send(k as u64, k)).collect();
    assert_eq!(got, brute_force(&arrivals, &lost, n));
}

#[test]
fn peeking_shows_a_zero_delay_value_without_sending_it() {
    let mut c = Channel::new(&spec(0.0), H, 0, -1i64).unwrap();
    assert_eq!(
        c.peek(0, &5),
        Delivery {
            value: 5,
            passes_through: true
        }
    );
    assert_eq!(c.receive(0), -1);
    assert_eq!(c.send(0, 6), 6);
    let mut d = Channel::new(&spec(2e-3), H, 0, -1i64).unwrap();
    d.send(0, 10);
    assert_eq!(
        d.peek(1, &11),
        Delivery {
            value: -1,
            passes_through: false
        }
    );
    d.send(1, 11);
    assert_eq!(d.peek(2, &12).value, 10);
    assert_eq!(d.in_flight(), 1);
}

#[test]
fn channels_are_deterministic_by_seed_and_stream() {
    let s = jittered(Order::OutOfOrder);
    let run = |seed, stream| {
        let mut c = Channel::new(&ChannelSpec { seed, ..s.clone() }, H, stream, -1i64).unwrap();
        (0..500).map(|k| c.send(k as u64, k)).collect::<Vec<_>>()
    };
    assert_eq!(run(7, 0), run(7, 0));
    assert_ne!(run(7, 0), run(8, 0));
    assert_ne!(run(7, 0), run(7, 1));
}

#[test]
fn bad_values_are_named() {
    let err = |s: ChannelSpec| Channel::new(&s, H, 0, 0.0).unwrap_err();
    assert_eq!(err(spec(-1e-3)).field, "delay");
    assert_eq!(err(spec(f64::NAN)).field, "delay");
    let with = |f: &dyn Fn(&mut ChannelSpec)| {
        let mut s = ChannelSpec::default();
        f(&mut s);
        s
    };
    assert_eq!(
        err(with(&|s| s.jitter = Jitter::Uniform { max: f64::INFINITY })).field,
        "jitter.max"
    );
    assert_eq!(
        err(with(&|s| s.jitter = Jitter::Exponential { mean: -1.0 })).field,
        "jitter.mean"
    );
    assert_eq!(
        err(with(&|s| s.loss = Loss::Independent { probability: 1.5 })).field,
        "loss.probability"
    );
    let ge = |bad_to_good| Loss::GilbertElliott {
        good_to_bad: 0.1,
        bad_to_good,
        loss_good: 0.0,
        loss_bad: 1.0,
    };
    assert_eq!(err(with(&|s| s.loss = ge(-0.1))).field, "loss.bad_to_good");
    let e = err(with(&|s| s.period = Some(2.5e-3)));
    assert_eq!((e.field, e.value), ("period", 2.5e-3));
    assert!(
        e.to_string()
            .contains("whole multiple of the controller period"),
        "{e}"
    );
    assert_eq!(err(with(&|s| s.period = Some(0.0))).field, "period");
    assert_eq!(err(with(&|s| s.buffer = 0)).field, "buffer");
    // A delay of 20 s at 1 kHz keeps 20,001 packets in flight.
    let e = err(ChannelSpec {
        delay: 20.0,
        buffer: 10_000,
        ..ChannelSpec::default()
    });
    assert_eq!(e.field, "buffer");
    assert_eq!(
        Channel::new(&ChannelSpec::default(), 0.0, 0, 0.0)
            .unwrap_err()
            .field,
        "tick"
    );
}

#[test]
fn a_spec_reads_from_toml_and_rejects_unknown_keys() {
    let s: ChannelSpec = toml::from_str(
        r#"
        delay = 0.05
        jitter = { kind = "uniform", max = 0.01 }
        order = "out_of_order"
        loss = { kind = "gilbert_elliott", good_to_bad = 0.01, bad_to_good = 0.3 }
        period = 0.002
        seed = 4
        "#,
    )
    .unwrap();
    assert_eq!(
        s,
        ChannelSpec {
            delay: 0.05,
            jitter: Jitter::Uniform { max: 0.01 },
            order: Order::OutOfOrder,
            loss: Loss::GilbertElliott {
                good_to_bad: 0.01,
                bad_to_good: 0.3,
                loss_good: 0.0,
                loss_bad: 1.0
            },
            period: Some(0.002),
            buffer: 100_000,
            seed: 4,
        }
    );
    assert_eq!(
        toml::from_str::<ChannelSpec>("").unwrap(),
        ChannelSpec::default()
    );
    let e = toml::from_str::<ChannelSpec>("delay = 0.1\ndelya = 0.2").unwrap_err();
    assert!(e.to_string().contains("delya"), "{e}");
    let e = toml::from_str::<ChannelSpec>("jitter = { kind = \"uniform\", maxx = 1 }").unwrap_err();
    assert!(e.to_string().contains("maxx"), "{e}");
}
