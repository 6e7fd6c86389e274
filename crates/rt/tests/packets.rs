//! The wire formats: layouts at their documented offsets, round trips, refusals, and no panic on
//! any bytes.

use mca_rt::packet::moog::{self, Word};
use mca_rt::packet::{beamng, generic_input, generic_output, Dofs, PacketError, VehicleSample};
use proptest::prelude::*;

#[test]
fn the_generic_input_packet_is_little_endian_at_its_offsets() {
    let s = VehicleSample {
        seq: Some(0x0102_0304),
        time_s: Some(12.5),
        f: [1.5, -2.25],
        speed: Some(30.0),
        vert: None,
        rates: None,
    };
    let b = generic_input::encode(&s);
    assert_eq!(b.len(), 32);
    assert_eq!(&b[0..4], b"MCAI");
    assert_eq!(&b[4..6], &[1, 0]);
    assert_eq!(&b[6..8], &[1, 0]);
    assert_eq!(&b[8..12], &[4, 3, 2, 1]);
    assert_eq!(&b[12..20], &12.5f64.to_le_bytes());
    assert_eq!(&b[20..24], &1.5f32.to_le_bytes());
    assert_eq!(&b[24..28], &(-2.25f32).to_le_bytes());
    assert_eq!(generic_input::decode(&b), Ok(s));
    let mut no_speed = b;
    no_speed[6] = 0;
    assert_eq!(generic_input::decode(&no_speed).unwrap().speed, None);
}

#[test]
fn refusals_name_the_problem() {
    let b = generic_input::encode(&VehicleSample {
        seq: Some(1),
        time_s: Some(0.0),
        f: [0.0; 2],
        speed: None,
        vert: None,
        rates: None,
    });
    assert_eq!(
        generic_input::decode(&b[..31]),
        Err(PacketError::Size { got: 31, want: 32 })
    );
    let mut m = b;
    m[0] = b'X';
    assert_eq!(generic_input::decode(&m), Err(PacketError::Magic));
    let mut v = b;
    v[4] = 2;
    assert_eq!(generic_input::decode(&v), Err(PacketError::Version(2)));
    assert_eq!(
        PacketError::Size { got: 31, want: 32 }.to_string(),
        "31 bytes, the format has 32"
    );
    let mut w = moog::encode_command(&moog::Command {
        word: Word::Park,
        dofs: Dofs::default(),
    });
    w[3] = 99;
    assert_eq!(moog::decode_command(&w), Err(PacketError::CommandWord(99)));
}

#[test]
fn beamng_packets_carry_the_specific_force_in_iso_axes() {
    let p = beamng::level([1.2, -0.7], 20.0);
    let b = beamng::encode(&p);
    assert_eq!(b.len(), 88);
    assert_eq!(&b[0..4], b"BNG1");
    // acceleration x (offset 28) is the lateral, y (offset 32) minus the longitudinal
    assert_eq!(&b[28..32], &(-0.7f32).to_le_bytes());
    assert_eq!(&b[32..36], &(-1.2f32).to_le_bytes());
    // the up vector's z (offset 48)
    assert_eq!(&b[48..52], &1.0f32.to_le_bytes());
    let back = beamng::decode(&b).unwrap();
    let f = beamng::specific_force(&back, 9.81, true);
    assert!(
        (f[0] - 1.2).abs() < 1e-6 && (f[1] + 0.7).abs() < 1e-6,
        "{f:?}"
    );
    // standing on a slope nose up, the seat pushes the driver forward (positive long, as when
    // accelerating); on a bank right side down it pushes the driver left (positive lat)
    let hill = beamng::Packet {
        pitch: 0.1,
        ..beamng::Packet::default()
    };
    let f = beamng::specific_force(&hill, 9.81, true);
    assert!((f[0] - 9.81 * 0.1f64.sin()).abs() < 1e-6 && f[1].abs() < 1e-12);
    assert_eq!(beamng::specific_force(&hill, 9.81, false), [0.0, 0.0]);
    let bank = beamng::Packet {
        roll: 0.05,
        ..beamng::Packet::default()
    };
    let f = beamng::specific_force(&bank, 9.81, true);
    assert!((f[1] - 9.81 * (0.05f64).sin()).abs() < 1e-6, "{f:?}");
}

#[test]
fn moog_packets_are_big_endian_in_the_moogs_axes() {
    let d = Dofs {
        q: [0.1, 0.2, 0.03, 0.04, 0.05, 0.06],
    };
    let b = moog::encode_command(&moog::Command {
        word: Word::NewPosition,
        dofs: d,
    });
    assert_eq!(b.len(), 32);
    assert_eq!(&b[0..4], &130u32.to_be_bytes());
    // roll, pitch (nose up), heave (down), surge, yaw (right), lateral (right)
    let at = |o: usize| f32::from_be_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]]);
    assert_eq!(at(4), 0.04);
    assert_eq!(at(8), -0.05);
    assert_eq!(at(12), -0.03);
    assert_eq!(at(16), 0.1);
    assert_eq!(at(20), -0.06);
    assert_eq!(at(24), -0.2);
    let c = moog::decode_command(&b).unwrap();
    assert_eq!(c.word, Word::NewPosition);
    for i in 0..6 {
        assert!((c.dofs.q[i] - d.q[i]).abs() < 1e-7);
    }
    let r = moog::Response {
        faults: moog::fault::WATCHDOG | moog::fault::ENVELOPE,
        io: 7,
        state: moog::state::FAULT1,
        dofs: d,
    };
    let rb = moog::encode_response(&r);
    assert_eq!(rb.len(), 40);
    assert_eq!(&rb[0..4], &0x0082u32.to_be_bytes());
    assert_eq!(&rb[8..12], &8u32.to_be_bytes());
    let back = moog::decode_response(&rb).unwrap();
    assert_eq!((back.faults, back.io, back.state), (0x82, 7, 8));
    assert_eq!(moog::fault::names(back.faults), "watchdog|envelope");
    assert_eq!(moog::state::name(back.state), "fault-1");
    for w in [130, 160, 170, 180, 210, 220] {
        assert_eq!(Word::of(w).map(|w| w as u32), Some(w));
    }
}

#[test]
fn generic_output_packets_round_trip() {
    let p = generic_output::PosePacket {
        word: Word::Engage,
        seq: 77,
        supervisor: 2,
        time_s: 3.25,
        dofs: Dofs {
            q: [0.1, -0.1, 0.0, 0.01, -0.02, 0.0],
        },
        legs: [1.1, 1.2, 1.3, 1.4, 1.5, 1.6],
    };
    let b = generic_output::encode_pose(&p);
    assert_eq!(b.len(), generic_output::POSE_LEN);
    assert_eq!(&b[0..4], b"MCAO");
    assert_eq!(&b[6..8], &180u16.to_le_bytes());
    assert_eq!(&b[8..12], &77u32.to_le_bytes());
    let q = generic_output::decode_pose(&b).unwrap();
    assert_eq!(
        (q.word, q.seq, q.supervisor, q.time_s),
        (Word::Engage, 77, 2, 3.25)
    );
    assert!((q.legs[5] - 1.6).abs() < 1e-6);
    let f = generic_output::Feedback {
        seq: 9,
        state: 3,
        faults: 0,
        dofs: p.dofs,
        legs: p.legs,
    };
    let fb = generic_output::encode_feedback(&f);
    assert_eq!(fb.len(), generic_output::FEEDBACK_LEN);
    let g = generic_output::decode_feedback(&fb).unwrap();
    assert_eq!((g.seq, g.state, g.faults), (9, 3, 0));
}

#[test]
fn keyed_packets_authenticate_and_nothing_else_passes() {
    let key = mca_rt::config::parse_key("000102030405060708090a0b0c0d0e0f").unwrap();
    let mac = generic_input::keyed(&key);
    let other = generic_input::keyed(&[7u8; 16]);
    let s = VehicleSample {
        seq: Some(42),
        time_s: Some(1.5),
        f: [1.25, -0.5],
        speed: Some(20.0),
        vert: None,
        rates: None,
    };
    let b = generic_input::encode_keyed(&s, &mac);
    assert_eq!(b.len(), 64);
    assert_eq!(u16::from_le_bytes([b[4], b[5]]), 2);
    assert_eq!(generic_input::decode_keyed(&b, &mac).unwrap(), s);
    // the wrong key, a changed byte, a plain packet, a keyed one to a keyless serve
    assert_eq!(
        generic_input::decode_keyed(&b, &other),
        Err(PacketError::Authentication)
    );
    for at in [0usize, 4, 9, 21, 40, 63] {
        let mut t = b;
        t[at] ^= 0x10;
        assert!(generic_input::decode_keyed(&t, &mac).is_err(), "byte {at}");
    }
    let plain = generic_input::encode(&s);
    assert_eq!(
        generic_input::decode_keyed(&plain, &mac),
        Err(PacketError::Authentication)
    );
    assert_eq!(generic_input::decode(&b), Err(PacketError::Authentication));
    // keys: hex, at least 16 bytes
    assert!(mca_rt::config::parse_key("00112233")
        .unwrap_err()
        .contains("at least 16"));
    assert!(mca_rt::config::parse_key("zz").unwrap_err().contains("hex"));
    assert_eq!(
        mca_rt::config::parse_key(" 00112233445566778899aabbccddeeff\n")
            .unwrap()
            .len(),
        16
    );
}

#[test]
fn senders_match_by_address_port_and_network() {
    use mca_rt::config::Sender;
    let a = |s: &str| s.parse::<std::net::SocketAddr>().unwrap();
    let host = Sender::parse("10.0.0.5").unwrap();
    assert!(host.matches(&a("10.0.0.5:4000")) && !host.matches(&a("10.0.0.6:4000")));
    // an IPv4 address written as IPv6 is that address
    assert!(host.matches(&a("[::ffff:10.0.0.5]:4000")));
    let port = Sender::parse("10.0.0.5:4000").unwrap();
    assert!(port.matches(&a("10.0.0.5:4000")) && !port.matches(&a("10.0.0.5:4001")));
    let net = Sender::parse("192.168.1.0/24").unwrap();
    assert!(net.matches(&a("192.168.1.77:1")) && !net.matches(&a("192.168.2.1:1")));
    assert!(Sender::parse("0.0.0.0/0")
        .unwrap()
        .matches(&a("8.8.8.8:53")));
    let v6 = Sender::parse("fd00::/8").unwrap();
    assert!(v6.matches(&a("[fd12::1]:9")) && !v6.matches(&a("[fe80::1]:9")));
    for bad in ["10.0.0.0/33", "host", "10.0.0/8", "::/129", ""] {
        assert!(Sender::parse(bad).is_none(), "{bad}");
    }
}

#[test]
fn input_senders_and_keys_are_checked_by_name() {
    use mca_rt::config::{InputConfig, InputKind};
    let err = |c: InputConfig| c.validate().unwrap_err().to_string();
    let open = InputConfig {
        listen: "0.0.0.0:4444".into(),
        ..InputConfig::default()
    };
    assert!(err(open.clone()).contains("input.from must name the senders"));
    assert!(InputConfig {
        from: vec!["192.168.1.0/24".into()],
        ..open.clone()
    }
    .validate()
    .is_ok());
    let e = err(InputConfig {
        from: vec!["192.168.1.20".into(), "nowhere".into()],
        ..open
    });
    assert!(e.contains("input.from[1] = nowhere"), "{e}");
    let e = err(InputConfig {
        kind: InputKind::Beamng,
        key_file: "k".into(),
        ..InputConfig::default()
    });
    assert!(e.contains("input.key_file") && e.contains("BeamNG"), "{e}");
    let e = InputConfig {
        key_file: "/no/such/key".into(),
        ..InputConfig::default()
    }
    .key()
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("input.key_file = /no/such/key") && e.contains("cannot be read"),
        "{e}"
    );
}

proptest! {
    /// Whatever arrives, every decoder answers and none panics; a packet it accepts has the
    /// format's length.
    #[test]
    fn no_bytes_make_a_decoder_panic(b in proptest::collection::vec(any::<u8>(), 0..200)) {
        if generic_input::decode(&b).is_ok() { prop_assert_eq!(b.len(), 32); }
        if beamng::decode(&b).is_ok() { prop_assert_eq!(b.len(), 88); }
        if moog::decode_command(&b).is_ok() { prop_assert_eq!(b.len(), 32); }
        if moog::decode_response(&b).is_ok() { prop_assert_eq!(b.len(), 40); }
        let _ = generic_output::decode_pose(&b);
        let _ = generic_output::decode_feedback(&b);
        let mac = generic_input::keyed(&[1u8; 16]);
        prop_assert!(generic_input::decode_keyed(&b, &mac).is_err());
    }

    /// The same with the right length and magic: only the fields vary.
    #[test]
    fn no_fields_make_a_decoder_panic(mut b in proptest::collection::vec(any::<u8>(), 88)) {
        b[0..4].copy_from_slice(b"BNG1");
        let p = beamng::decode(&b).unwrap();
        let _ = beamng::specific_force(&p, 9.81, true);
        b[0..4].copy_from_slice(b"MCAI");
        let _ = generic_input::decode(&b[..32]);
    }
}

/// Version 3 carries the vertical force and the three angular rates at their offsets after
/// version 1's fields; a sample without them is still written in version 1 (what every reader
/// before reads); version 4 is version 3 authenticated; every malformed packet is refused by
/// what is wrong with it.
#[test]
fn the_six_dof_input_packet_is_version_3_at_its_offsets() {
    let s = VehicleSample {
        seq: Some(7),
        time_s: Some(1.25),
        f: [0.5, -0.25],
        speed: None,
        vert: Some(-1.5),
        rates: Some([0.01, -0.02, 0.3]),
    };
    let b = generic_input::encode(&s);
    assert_eq!(b.len(), generic_input::SIX_LEN);
    assert_eq!(&b[4..6], &[3, 0]);
    assert_eq!(&b[6..8], &[6, 0]);
    assert_eq!(&b[32..36], &(-1.5f32).to_le_bytes());
    assert_eq!(&b[36..40], &0.01f32.to_le_bytes());
    assert_eq!(&b[40..44], &(-0.02f32).to_le_bytes());
    assert_eq!(&b[44..48], &0.3f32.to_le_bytes());
    let back = generic_input::decode(&b).unwrap();
    assert_eq!(back.vert, Some(f64::from(-1.5f32)));
    assert_eq!(back.rates.unwrap()[2], f64::from(0.3f32));
    assert_eq!(back.reference()[3], f64::from(0.3f32));
    // flags clear: the fields are not valid, and the reference has 0 there
    let mut none = b;
    none[6] = 0;
    let n = generic_input::decode(&none).unwrap();
    assert_eq!((n.vert, n.rates), (None, None));
    assert_eq!(n.reference()[2], 0.0);
    // a version 3 packet of version 1's length, and a version 1 of version 3's, are refused
    let mut short = generic_input::encode(&VehicleSample::planar(Some(1), None, [0.0; 2], None));
    short[4] = 3;
    assert_eq!(generic_input::decode(&short), Err(PacketError::Version(3)));
    let mut long = b;
    long[4] = 1;
    assert_eq!(generic_input::decode(&long), Err(PacketError::Version(1)));
    assert_eq!(
        generic_input::decode(&b[..40]),
        Err(PacketError::Size { got: 40, want: 32 })
    );
    // authenticated: version 4, 80 bytes; a changed rate fails the check; a plain version 3
    // packet where a key is configured, and a keyed one where none is, are refused
    let mac = generic_input::keyed(b"0123456789abcdef");
    let k = generic_input::encode_keyed(&s, &mac);
    assert_eq!(k.len(), generic_input::KEYED_SIX_LEN);
    assert_eq!(&k[4..6], &[4, 0]);
    assert_eq!(
        generic_input::decode_keyed(&k, &mac).unwrap().vert,
        back.vert
    );
    let mut t = k;
    t[44] ^= 1;
    assert_eq!(
        generic_input::decode_keyed(&t, &mac),
        Err(PacketError::Authentication)
    );
    assert_eq!(
        generic_input::decode_keyed(&b, &mac),
        Err(PacketError::Authentication)
    );
    assert_eq!(generic_input::decode(&k), Err(PacketError::Authentication));
    // a sample without heave or yaw is version 2 when keyed, as before
    let k1 =
        generic_input::encode_keyed(&VehicleSample::planar(None, None, [1.0, 0.0], None), &mac);
    assert_eq!((k1.len(), k1[4]), (generic_input::KEYED_LEN, 2));
}

/// BeamNG's vertical acceleration (gravity not included, z up) is the vertical specific force
/// minus g on a level road, with the tilt's share of gravity where `tilt_gravity`; its yaw rate
/// is ISO's, its pitch rate flipped into ISO's nose down.
#[test]
fn beamng_gives_the_vertical_force_and_the_yaw_rate() {
    let mut p = beamng::level_six(&mca_model::Output::new(1.0, -0.5, 2.0, 0.25), 10.0);
    let back = beamng::decode(&beamng::encode(&p)).unwrap();
    assert_eq!(beamng::specific_force(&back, 9.81, false), [1.0, -0.5]);
    assert_eq!(beamng::vertical_force(&back, 9.81, false), 2.0);
    assert_eq!(beamng::rates(&back)[2], 0.25);
    p.pitch = 0.1;
    p.roll = -0.2;
    p.rates = [0.1, 0.2, 0.3];
    let want = 2.0 + 9.81 * ((0.1f32 as f64).cos() * (-0.2f32 as f64).cos() - 1.0);
    assert!((beamng::vertical_force(&p, 9.81, true) - want).abs() < 1e-12);
    let r = beamng::rates(&p);
    assert_eq!(
        r,
        [f64::from(0.1f32), -f64::from(0.2f32), f64::from(0.3f32)]
    );
}
