//! The hardware clients against their emulators on loopback: the LabJack T7 over Modbus TCP and
//! the Galil over its ASCII protocol, including the faults a client must survive.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpListener};
use std::time::{Duration, Instant};

use wmra::backend::hw::galil::{Galil, GalilError};
use wmra::backend::hw::labjack::{f32_to_words, LabJack, LabJackError};
use wmra::backend::hw::t7_map::AIN0;
use wmra::emulate::galil::GalilEmulator;
use wmra::emulate::labjack::{LabJackEmulator, LabJackFault};

const TIMEOUT: Duration = Duration::from_millis(500);

fn loopback() -> SocketAddr {
    "127.0.0.1:0".parse().expect("loopback address")
}

fn labjack() -> (LabJackEmulator, LabJack) {
    let emulator = LabJackEmulator::start(loopback()).expect("LabJack emulator starts");
    let client = LabJack::connect(emulator.local_addr(), TIMEOUT).expect("LabJack connects");
    (emulator, client)
}

fn galil() -> (GalilEmulator, Galil) {
    let emulator = GalilEmulator::start(loopback()).expect("Galil emulator starts");
    let client = Galil::connect(emulator.local_addr(), TIMEOUT).expect("Galil connects");
    (emulator, client)
}

/// Asserts that `call` failed, and within the timeout plus a second.
fn assert_bounded<T: std::fmt::Debug, E>(started: Instant, result: Result<T, E>) -> E {
    let elapsed = started.elapsed();
    assert!(
        elapsed < TIMEOUT + Duration::from_secs(1),
        "took {elapsed:?}"
    );
    result.expect_err("the call must fail")
}

// ---- LabJack ----

#[test]
fn labjack_connect_reads_product_serial_and_firmware() {
    let emulator = LabJackEmulator::start(loopback()).unwrap();
    {
        let state = emulator.state();
        let mut s = state.lock().unwrap();
        s.serial = 470_012_345;
        s.firmware = 1.0299;
    }
    let client = LabJack::connect(emulator.local_addr(), TIMEOUT).unwrap();
    let info = client.info();
    assert_eq!(info.product_id, 7);
    assert_eq!(info.serial, 470_012_345);
    assert!((info.firmware - 1.0299).abs() < 1e-6, "{}", info.firmware);
}

#[test]
fn labjack_t4_is_accepted_and_other_products_are_rejected() {
    let emulator = LabJackEmulator::start(loopback()).unwrap();
    emulator.state().lock().unwrap().product_id = 4.0;
    let t4 = LabJack::connect(emulator.local_addr(), TIMEOUT).unwrap();
    assert_eq!(t4.info().product_id, 4);

    emulator.state().lock().unwrap().product_id = 8.0;
    let err = LabJack::connect(emulator.local_addr(), TIMEOUT).unwrap_err();
    assert_eq!(err, LabJackError::WrongProduct { value: 8.0 });
    assert!(err.to_string().contains('8'), "{err}");
}

#[test]
fn labjack_connect_to_nothing_is_a_connect_error() {
    let addr = LabJackEmulator::start(loopback()).unwrap().local_addr(); // dropped: port closed
    let err = LabJack::connect(addr, TIMEOUT).unwrap_err();
    assert!(
        matches!(&err, LabJackError::Connect { addr: a, .. } if *a == addr),
        "{err}"
    );
}

#[test]
fn labjack_ain_read_returns_the_states_volts_in_the_order_asked() {
    let (emulator, mut client) = labjack();
    {
        let state = emulator.state();
        let mut s = state.lock().unwrap();
        s.ain_v[0] = 1.25;
        s.ain_v[3] = 4.321_987;
        s.ain_v[13] = -0.007_5;
        s.ain_v[5] = 9.0;
    }
    let volts = client.read_ain(&[3, 0, 13]).unwrap();
    let expected = [4.321_987, 1.25, -0.007_5];
    for (v, e) in volts.iter().zip(expected) {
        assert!((v - e).abs() < 1e-6, "{v} != {e}");
    }
    assert_eq!(volts.len(), 3);
    assert_eq!(client.read_ain(&[]).unwrap(), Vec::<f64>::new());
    let err = client.read_ain(&[14]).unwrap_err();
    assert!(matches!(err, LabJackError::OutOfRange { .. }), "{err}");
}

#[test]
fn labjack_tdac_and_dac_writes_land_in_the_state() {
    let (emulator, mut client) = labjack();
    emulator.requests(true);
    client.write_tdac(0, 2.5).unwrap();
    client.write_tdac(1, 7.75).unwrap();
    // One LJTick-DAC channel per request (the LJTick-DAC updates one channel per
    // low-level communication).
    let writes: Vec<(u16, u16)> = emulator
        .requests(true)
        .iter()
        .map(|r| (r.address, r.count))
        .collect();
    assert_eq!(writes, [(30000, 2), (30002, 2)]);
    client.write_dac(1, 3.3).unwrap();
    let state = emulator.state();
    let s = state.lock().unwrap();
    assert_eq!(s.tdac_v, [2.5, 7.75]);
    assert!((s.dac_v[1] - 3.3).abs() < 1e-6);
    assert_eq!(s.dac_v[0], 0.0);
}

#[test]
fn labjack_words_are_big_endian_high_word_first() {
    assert_eq!(f32_to_words(1.0), [0x3F80, 0x0000]);
    let (emulator, mut client) = labjack();
    emulator.state().lock().unwrap().ain_v[0] = 1.0;
    assert_eq!(client.read_raw(AIN0).unwrap(), [0x3F80, 0x0000]);
    emulator.state().lock().unwrap().ain_v[0] = -2.5;
    assert_eq!(client.read_raw(AIN0).unwrap(), [0xC020, 0x0000]);
}

#[test]
fn labjack_out_of_range_tdac_is_refused_before_sending() {
    let (emulator, mut client) = labjack();
    client.write_tdac(0, 1.0).unwrap();
    client.write_tdac(1, 2.0).unwrap();
    // A server that never answers: anything actually sent would end in a timeout.
    emulator.set_fault(LabJackFault::Silent);
    for (channel, v) in [
        (0, 10.5),
        (1, -0.1),
        (0, f64::NAN),
        (1, f64::INFINITY),
        (22, 1.0),
    ] {
        let started = Instant::now();
        let err = client.write_tdac(channel, v).unwrap_err();
        assert!(started.elapsed() < TIMEOUT / 2, "{err} took too long");
        assert!(
            matches!(&err, LabJackError::OutOfRange { register, .. } if register.starts_with("TDAC")),
            "{err}"
        );
    }
    let err = client.write_dac(0, 5.5).unwrap_err();
    assert!(matches!(err, LabJackError::OutOfRange { .. }), "{err}");
    assert_eq!(emulator.state().lock().unwrap().tdac_v, [1.0, 2.0]);
    emulator.kill();
}

#[test]
fn labjack_quadrature_reads_a_negative_count_once_enabled() {
    let (emulator, mut client) = labjack();
    emulator.state().lock().unwrap().quadrature[2] = -1234;
    client.enable_quadrature(2).unwrap();
    client.enable_quadrature(6).unwrap();
    {
        let state = emulator.state();
        let mut s = state.lock().unwrap();
        assert_eq!(&s.ef_enable[2..4], &[1, 1]);
        assert_eq!(&s.ef_index[2..4], &[10, 10]);
        assert_eq!(&s.ef_enable[6..8], &[1, 1]);
        s.quadrature[6] = 987_654;
    }
    assert_eq!(client.read_quadrature(2).unwrap(), -1234);
    assert_eq!(client.read_quadrature(6).unwrap(), 987_654);
    // Enabling again re-runs the disable / index / enable sequence without an exception.
    client.enable_quadrature(2).unwrap();
    let err = client.read_quadrature(3).unwrap_err();
    assert!(matches!(err, LabJackError::OutOfRange { .. }), "{err}");
}

/// On the T7 "DIO-EF reads work when disabled and do not return an error"
/// (`ljm_constants.json`, DIO#(0:22)_EF_ENABLE): the emulator answers such a read with a value,
/// so the client reads the setup back after enabling instead of trusting the reads.
#[test]
fn labjack_a_disabled_quadrature_pair_reads_without_error_so_enabling_is_read_back() {
    let (emulator, mut client) = labjack();
    emulator.state().lock().unwrap().quadrature[2] = -1234;
    assert_eq!(client.read_quadrature(2).unwrap(), 0);
    emulator.set_fault(LabJackFault::DroppedWrites);
    let err = client.enable_quadrature(2).unwrap_err();
    assert!(
        matches!(&err, LabJackError::NotConfigured { register, .. } if register.contains("DIO2_EF_INDEX")),
        "{err}"
    );
    emulator.set_fault(LabJackFault::None);
    client.enable_quadrature(2).unwrap();
    assert_eq!(client.read_quadrature(2).unwrap(), -1234);
}

/// The T7 reads quadrature only on the DIO pairs 0/1, 2/3 and 6/7 (T-series datasheet
/// 13.2.11): the client refuses DIO4 before sending, and the emulated T7 refuses to enable it.
#[test]
fn labjack_quadrature_on_dio4_is_refused_by_the_client_and_by_the_emulated_t7() {
    let (emulator, mut client) = labjack();
    let err = client.enable_quadrature(4).unwrap_err();
    assert!(matches!(err, LabJackError::OutOfRange { .. }), "{err}");
    assert!(err.to_string().contains("6/7"), "{err}");
    let mut s = emulator.state().lock().unwrap().clone();
    s.write_registers(44108, &[0, 10]).unwrap();
    assert!(s.write_registers(44008, &[0, 1]).is_err());
}

#[test]
fn labjack_unmapped_register_is_an_exception_naming_it() {
    let (_emulator, mut client) = labjack();
    let err = client.read_raw(1234).unwrap_err();
    match &err {
        LabJackError::Exception {
            register, code: 2, ..
        } => assert!(register.contains("1234"), "{err}"),
        other => panic!("expected exception 2, got {other}"),
    }
    assert!(err.to_string().contains("illegal data address"), "{err}");
    // The connection is still good afterwards.
    assert!(client.read_ain(&[0]).is_ok());
}

#[test]
fn labjack_kill_mid_session_errors_within_the_timeout() {
    let (emulator, mut client) = labjack();
    client.read_ain(&[0, 1]).unwrap();
    emulator.kill();
    let started = Instant::now();
    let err = assert_bounded(started, client.read_ain(&[0, 1]));
    assert!(
        matches!(&err, LabJackError::Io { register, .. } | LabJackError::Timeout { register, .. } if register.contains("AIN0")),
        "{err}"
    );
    let started = Instant::now();
    let err = assert_bounded(started, client.write_tdac(0, 1.0));
    assert!(!matches!(err, LabJackError::OutOfRange { .. }), "{err}");
    let err = LabJack::connect(emulator.local_addr(), TIMEOUT).unwrap_err();
    assert!(matches!(err, LabJackError::Connect { .. }), "{err}");
}

#[test]
fn labjack_malformed_replies_are_malformed_errors() {
    let (emulator, mut client) = labjack();
    emulator.set_fault(LabJackFault::MalformedReplies);
    let err = client.read_ain(&[0]).unwrap_err();
    assert!(
        matches!(&err, LabJackError::Malformed { register, .. } if register.contains("AIN0")),
        "{err}"
    );
    drop(client);

    let (emulator, mut client) = labjack();
    emulator.set_fault(LabJackFault::MalformedReplies);
    let err = client.write_tdac(0, 1.0).unwrap_err();
    assert!(
        matches!(&err, LabJackError::Malformed { register, .. } if register.contains("TDAC0")),
        "{err}"
    );
}

#[test]
fn labjack_short_replies_are_malformed_errors() {
    let (emulator, mut client) = labjack();
    emulator.set_fault(LabJackFault::ShortReplies);
    let err = client.read_ain(&[0, 1]).unwrap_err();
    assert!(
        matches!(&err, LabJackError::Malformed { detail, .. } if detail.contains("asked for 4")),
        "{err}"
    );
    let err = client.write_tdac(0, 1.0).unwrap_err();
    assert!(matches!(err, LabJackError::Malformed { .. }), "{err}");
    emulator.set_fault(LabJackFault::None);
    assert!(client.read_ain(&[0]).is_ok());
}

#[test]
fn labjack_silent_device_is_a_timeout() {
    let (emulator, mut client) = labjack();
    emulator.set_fault(LabJackFault::Silent);
    let started = Instant::now();
    let err = assert_bounded(started, client.read_quadrature(2));
    assert!(
        matches!(&err, LabJackError::Timeout { register, timeout } if register.contains("DIO2_EF_READ_A") && *timeout == TIMEOUT),
        "{err}"
    );
    assert!(started.elapsed() >= TIMEOUT);
}

// ---- Galil ----

#[test]
fn galil_connect_reads_firmware_and_serial() {
    let emulator = GalilEmulator::start(loopback()).unwrap();
    emulator.state().lock().unwrap().serial = "54321".to_owned();
    let client = Galil::connect(emulator.local_addr(), TIMEOUT).unwrap();
    assert_eq!(client.info().firmware, "DMC2183 Rev 1.0o");
    assert_eq!(client.info().serial, "54321");
}

#[test]
fn galil_tp_parses_all_eight_positions() {
    let (emulator, mut client) = galil();
    emulator.state().lock().unwrap().position_counts = [100, -20, 0, 3, 4, -5, 6, 1_000_000];
    assert_eq!(
        client.tell_position().unwrap(),
        [100, -20, 0, 3, 4, -5, 6, 1_000_000]
    );
}

#[test]
fn galil_jog_servoes_sets_speeds_and_begins_once() {
    let (emulator, mut client) = galil();
    client.jog(&[100, -200, 0, 5, 0, 0, 0, 7]).unwrap();
    {
        let state = emulator.state();
        let s = state.lock().unwrap();
        assert_eq!(s.servo_on, [true; 8]);
        assert_eq!(s.jogging, [true; 8]);
        assert_eq!(s.jog_counts_s, [100, -200, 0, 5, 0, 0, 0, 7]);
    }
    // The emulator answers BG on a running axis with error 22, so these would fail if BG
    // were sent again.
    for k in 1..=5 {
        client.jog(&[k, -k, 2 * k, 0, 0, 0, 0, 0]).unwrap();
        assert_eq!(
            emulator.state().lock().unwrap().jog_counts_s,
            [k as i64, -k as i64, 2 * k as i64, 0, 0, 0, 0, 0]
        );
    }
    assert_eq!(emulator.state().lock().unwrap().last_error.0, 0);
}

#[test]
fn galil_stop_clears_the_jog_and_the_next_jog_begins_again() {
    let (emulator, mut client) = galil();
    client.jog(&[10; 8]).unwrap();
    client.stop().unwrap();
    // 10 counts/s at the default DC of 256000 counts/s^2: at rest within 40 us.
    std::thread::sleep(Duration::from_millis(5));
    client.tell_position().unwrap();
    {
        let state = emulator.state();
        let s = state.lock().unwrap();
        assert_eq!(s.jogging, [false; 8]);
        assert_eq!(s.speed_counts_s, [0.0; 8]);
        assert_eq!(s.stop_code, [4; 8]);
        assert_eq!(s.servo_on, [true; 8]);
    }
    client.jog(&[-30; 8]).unwrap();
    let state = emulator.state();
    let s = state.lock().unwrap();
    assert_eq!(s.jogging, [true; 8]);
    assert_eq!(s.jog_counts_s, [-30; 8]);
}

/// A Galil `ST` decelerates at `DC` (stop code 4) and the axis stays in motion meanwhile, so
/// a `BG` before it is at rest is rejected with error 21, "Begin not valid while running"
/// (Galil command reference, `TC`; 22 is the limit-switch code).
#[test]
fn galil_st_decelerates_and_a_begin_before_rest_is_error_21() {
    let (emulator, mut client) = galil();
    client.servo_here().unwrap();
    client.set_ramps(&[100_000; 8]).unwrap();
    client.jog(&[50_000; 8]).unwrap();
    std::thread::sleep(Duration::from_millis(600));
    client.stop().unwrap();
    let err = client.jog(&[50_000; 8]).unwrap_err();
    assert!(
        matches!(&err, GalilError::Rejected { code: 21, message, .. } if message == "Begin not valid while running"),
        "{err}"
    );
    assert_eq!(client.command("SC A").unwrap(), "4");
    // 50000 counts/s at 100000 counts/s^2: at rest 0.5 s after the ST.
    std::thread::sleep(Duration::from_millis(700));
    client.jog(&[1_000; 8]).unwrap();
    assert_eq!(client.command("SC A").unwrap(), "0");
    assert_eq!(emulator.state().lock().unwrap().jogging, [true; 8]);
}

#[test]
fn galil_motor_off_then_jog_servoes_again() {
    let (emulator, mut client) = galil();
    client.jog(&[10; 8]).unwrap();
    client.stop().unwrap();
    client.wait_until_at_rest(TIMEOUT).unwrap();
    client.motor_off().unwrap();
    assert_eq!(emulator.state().lock().unwrap().servo_on, [false; 8]);
    // Without a fresh SH the emulator would answer BG with error 20 (motor off).
    client.jog(&[20; 8]).unwrap();
    let state = emulator.state();
    let s = state.lock().unwrap();
    assert_eq!(s.servo_on, [true; 8]);
    assert_eq!(s.jogging, [true; 8]);
}

/// `MO` right after `ST` may be refused while the axes decelerate: the client waits until
/// `_BGx` reads 0 on every axis, within a deadline, and names the axes still moving after it.
#[test]
fn galil_motor_off_waits_for_the_axes_to_come_to_rest_after_a_stop() {
    let (emulator, mut client) = galil();
    client.servo_here().unwrap();
    client.set_ramps(&[100_000; 8]).unwrap();
    client.jog(&[20_000; 8]).unwrap();
    std::thread::sleep(Duration::from_millis(300));
    client.stop().unwrap();
    // 20000 counts/s at 100000 counts/s^2: at rest 0.2 s after the ST.
    let err = client.motor_off().unwrap_err();
    assert!(
        matches!(&err, GalilError::Rejected { code: 7, .. }),
        "{err}"
    );
    let err = client
        .wait_until_at_rest(Duration::from_millis(20))
        .unwrap_err();
    assert!(
        matches!(&err, GalilError::StillMoving { axes, .. } if axes == "ABCDEFGH"),
        "{err}"
    );
    let started = Instant::now();
    client.wait_until_at_rest(TIMEOUT).unwrap();
    let waited = started.elapsed();
    assert!(waited < Duration::from_millis(250), "{waited:?}");
    client.motor_off().unwrap();
    let state = emulator.state();
    let s = state.lock().unwrap();
    assert_eq!(s.servo_on, [false; 8]);
    assert_eq!(s.speed_counts_s, [0.0; 8]);
}

#[test]
fn galil_abort_stops_and_the_next_jog_restarts() {
    let (emulator, mut client) = galil();
    client.jog(&[10; 8]).unwrap();
    client.abort().unwrap();
    assert_eq!(emulator.state().lock().unwrap().jogging, [false; 8]);
    client.jog(&[5; 8]).unwrap();
    assert_eq!(emulator.state().lock().unwrap().jogging, [true; 8]);
}

/// The emulated Galil with a looping program in thread 1 and every axis jogging.
fn jogging_beside_a_program_in_thread_1() -> (GalilEmulator, Galil) {
    let (emulator, mut client) = galil();
    client.download("#LOOP\rWT 10\rJP #LOOP").unwrap();
    client.command("XQ #LOOP,1").unwrap();
    client.jog(&[10; 8]).unwrap();
    (emulator, client)
}

/// Thread 1's `_XQ1`: the line it runs, -1 when stopped.
fn thread_1_line(client: &mut Galil) -> f64 {
    client.command("MG _XQ1").unwrap().parse().unwrap()
}

/// Galil's `AB` text: "If there is a program operating, AB also aborts the program unless a 1
/// argument is specified". The client's abort stops motion and leaves the failsafe's thread.
#[test]
fn galil_abort_leaves_the_program_threads_running() {
    let (emulator, mut client) = jogging_beside_a_program_in_thread_1();
    client.abort().unwrap();
    assert_eq!(emulator.state().lock().unwrap().jogging, [false; 8]);
    let line = thread_1_line(&mut client);
    assert!(
        line >= 0.0,
        "thread 1 still runs after the client's abort: {line}"
    );
    // A bare AB, as the controller takes it, ends the thread.
    client.command("AB").unwrap();
    assert_eq!(client.command("MG _XQ1").unwrap(), "-1.0000");
}

/// A bare `ST` from the host may stop program execution as well as motion (the emulator
/// models the command reference's wording as recalled): the client names the axes.
#[test]
fn galil_stop_names_the_axes_and_leaves_the_program_threads_running() {
    let (emulator, mut client) = jogging_beside_a_program_in_thread_1();
    client.stop().unwrap();
    assert_eq!(emulator.state().lock().unwrap().stop_code, [4; 8]);
    let line = thread_1_line(&mut client);
    assert!(
        line >= 0.0,
        "thread 1 still runs after the client's stop: {line}"
    );
    client.command("ST").unwrap();
    assert_eq!(client.command("MG _XQ1").unwrap(), "-1.0000");
}

#[test]
fn galil_jog_with_motors_turned_off_elsewhere_is_rejected_then_recovers() {
    let (emulator, mut client) = galil();
    client.servo_here().unwrap();
    emulator.state().lock().unwrap().servo_on = [false; 8];
    let err = client.jog(&[1; 8]).unwrap_err();
    assert!(
        matches!(&err, GalilError::Rejected { code: 20, command, .. } if command.starts_with("BG")),
        "{err}"
    );
    client.jog(&[1; 8]).unwrap();
    assert_eq!(emulator.state().lock().unwrap().jogging, [true; 8]);
}

#[test]
fn galil_injected_rejection_reports_the_tc1_code_and_text() {
    let (emulator, mut client) = galil();
    emulator.inject_rejection(7, "Command not valid while running");
    let err = client.servo_here().unwrap_err();
    assert_eq!(
        err,
        GalilError::Rejected {
            command: "SH".to_owned(),
            code: 7,
            message: "Command not valid while running".to_owned(),
        }
    );
    assert!(err.to_string().contains("Command not valid while running"));
    client.servo_here().unwrap();
}

#[test]
fn galil_unknown_command_is_code_1() {
    let (_emulator, mut client) = galil();
    let err = client.command("QQ #NOPE").unwrap_err();
    assert_eq!(
        err,
        GalilError::Rejected {
            command: "QQ #NOPE".to_owned(),
            code: 1,
            message: "Unrecognized command".to_owned(),
        }
    );
}

#[test]
fn galil_joined_or_multiline_commands_are_refused_unsent() {
    let (emulator, mut client) = galil();
    for bad in ["SH;BG", "SH\rBG", "MO\n"] {
        let err = client.command(bad).unwrap_err();
        assert!(matches!(err, GalilError::Invalid { .. }), "{err}");
    }
    assert_eq!(emulator.state().lock().unwrap().servo_on, [false; 8]);
    let err = client.begin_jog("AZ").unwrap_err();
    assert!(matches!(err, GalilError::Invalid { .. }), "{err}");
}

#[test]
fn galil_stalled_controller_is_a_timeout_and_recovers() {
    let (emulator, mut client) = galil();
    emulator.set_stalled(true);
    let started = Instant::now();
    let err = assert_bounded(started, client.tell_position());
    assert_eq!(
        err,
        GalilError::Timeout {
            command: "TP".to_owned(),
            timeout: TIMEOUT,
        }
    );
    assert!(started.elapsed() >= TIMEOUT);
    emulator.set_stalled(false);
    assert_eq!(client.tell_position().unwrap(), [0; 8]);
}

#[test]
fn galil_kill_mid_session_errors_within_the_timeout() {
    let (emulator, mut client) = galil();
    client.jog(&[1; 8]).unwrap();
    emulator.kill();
    let started = Instant::now();
    let err = assert_bounded(started, client.tell_position());
    assert!(
        matches!(&err, GalilError::Io { command, .. } | GalilError::Timeout { command, .. } if command == "TP"),
        "{err}"
    );
    let err = Galil::connect(emulator.local_addr(), TIMEOUT).unwrap_err();
    assert!(matches!(err, GalilError::Connect { .. }), "{err}");
}

#[test]
fn galil_serves_several_connections() {
    let (emulator, mut first) = galil();
    let mut second = Galil::connect(emulator.local_addr(), TIMEOUT).unwrap();
    first.jog(&[3; 8]).unwrap();
    emulator.state().lock().unwrap().position_counts = [9; 8];
    assert_eq!(second.tell_position().unwrap(), [9; 8]);
    second.stop().unwrap();
    assert_eq!(emulator.state().lock().unwrap().stop_code, [4; 8]);
}

/// A fake controller that answers each line in 3-byte pieces, a few milliseconds apart.
fn trickling_controller() -> SocketAddr {
    let listener = TcpListener::bind(loopback()).unwrap();
    let addr = listener.local_addr().unwrap();
    std::thread::spawn(move || {
        let Ok((mut stream, _)) = listener.accept() else {
            return;
        };
        let mut line = Vec::new();
        let mut byte = [0_u8; 1];
        while let Ok(1) = stream.read(&mut byte) {
            if byte[0] != b'\r' {
                line.push(byte[0]);
                continue;
            }
            let reply: &[u8] = match line.as_slice() {
                b"\x12\x16" => b"DMC2183 Rev 1.0o\r\n:",
                b"MG _BN" => b" 777.0000\r\n:",
                b"TP" => b" 100, -20, 0, 0, 0, 0, 0, 12345\r\n:",
                b"TC1" => b" 1 Unrecognized command\r\n:",
                _ => b"?",
            };
            line.clear();
            for piece in reply.chunks(3) {
                if stream.write_all(piece).is_err() {
                    return;
                }
                std::thread::sleep(Duration::from_millis(2));
            }
        }
    });
    addr
}

#[test]
fn galil_reply_split_across_reads_is_reassembled() {
    let mut client = Galil::connect(trickling_controller(), TIMEOUT).unwrap();
    assert_eq!(client.info().firmware, "DMC2183 Rev 1.0o");
    assert_eq!(client.info().serial, "777");
    assert_eq!(
        client.tell_position().unwrap(),
        [100, -20, 0, 0, 0, 0, 0, 12345]
    );
    let err = client.command("ZZ").unwrap_err();
    assert!(
        matches!(&err, GalilError::Rejected { code: 1, message, .. } if message == "Unrecognized command"),
        "{err}"
    );
}

/// A fake controller that answers a download as the DMC does, `::`, but with the second
/// (deferred) ack 30 ms after the first; other lines as `trickling_controller`, at once.
fn deferred_ack_controller() -> SocketAddr {
    let listener = TcpListener::bind(loopback()).unwrap();
    let addr = listener.local_addr().unwrap();
    std::thread::spawn(move || {
        let Ok((mut stream, _)) = listener.accept() else {
            return;
        };
        let mut line = Vec::new();
        let mut downloading = false;
        let mut byte = [0_u8; 1];
        while let Ok(1) = stream.read(&mut byte) {
            if downloading {
                if byte[0] == b'\\' {
                    downloading = false;
                    let _ = stream.write_all(b":");
                    std::thread::sleep(Duration::from_millis(30));
                    let _ = stream.write_all(b":");
                }
                continue;
            }
            if byte[0] != b'\r' {
                line.push(byte[0]);
                continue;
            }
            let reply: &[u8] = match line.as_slice() {
                b"DL" => {
                    downloading = true;
                    b""
                }
                b"\x12\x16" => b"DMC2183 Rev 1.0o\r\n:",
                b"MG _BN" => b" 777.0000\r\n:",
                b"TP" => b" 100, -20, 0, 0, 0, 0, 0, 12345\r\n:",
                _ => b"?",
            };
            line.clear();
            if stream.write_all(reply).is_err() {
                return;
            }
        }
    });
    addr
}

/// `DL` is answered with two acks (EPICS motorGalil, TMT galil-prototype): a client that took
/// the first for the whole reply would read the second as the next command's reply.
#[test]
fn galil_download_reads_both_acks_so_the_next_reply_is_its_own() {
    let mut client = Galil::connect(deferred_ack_controller(), TIMEOUT).unwrap();
    client.download("#A\rEN").unwrap();
    assert_eq!(client.command("MG _BN").unwrap(), "777.0000");
    assert_eq!(
        client.tell_position().unwrap(),
        [100, -20, 0, 0, 0, 0, 0, 12345]
    );
    // The same against the emulator, whose reply to a refused line is `?` then `::`.
    let (_emulator, mut client) = galil();
    client.download("#A\rEN").unwrap();
    assert_eq!(client.command("MG 5").unwrap(), "5.0000");
    let err = client.download(&"A=1;".repeat(30)).unwrap_err();
    assert!(
        matches!(&err, GalilError::Rejected { command, .. } if command == "DL"),
        "{err}"
    );
    assert_eq!(client.command("MG 6").unwrap(), "6.0000");
}

/// `DL` replaces the whole program memory: the failsafe's start halts every thread first (a
/// lab program in thread 0 included), so none runs a program that is being replaced.
#[test]
fn galil_failsafe_start_halts_every_thread_before_its_download() {
    use wmra::backend::hw::galil_failsafe::{self, GalilFailsafe};
    let (emulator, mut client) = galil();
    client.download("#LAB\rWT 10\rJP #LAB").unwrap();
    client.command("XQ #LAB,0").unwrap();
    client.command("XQ #LAB,5").unwrap();
    let m = wmra::model::RobotModel::load_default().unwrap();
    let hw = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("urdf/hw.toml");
    let hw = wmra::backend::hw::HwConfig::load(&hw, &m).unwrap();
    galil_failsafe::start(&mut client, &GalilFailsafe::generate(&hw)).unwrap();
    let threads = emulator.state().lock().unwrap().dmc.threads;
    let running: Vec<usize> = (0..8).filter(|&t| threads[t].is_some()).collect();
    assert_eq!(running, [galil_failsafe::THREAD]);
}

/// The T7 register addresses the crate uses, pinned to LabJack's documented numbers and
/// written out here as literals, independently of `t7_map`. Source: LabJack's register file
/// `ljm_constants.json` (github.com/labjack/ljm_constants, LabJack/LJM/ljm_constants.json),
/// the same numbers as the T-series datasheet's Modbus map (3.1).
#[test]
fn t7_register_addresses_are_labjacks_documented_numbers() {
    use wmra::backend::hw::t7_map as map;
    let documented: [(&str, u16, u16); 17] = [
        ("AIN0 (AIN#(0:254), FLOAT32)", map::AIN0, 0),
        ("DAC0 (DAC#(0:1), FLOAT32)", map::DAC0, 1000),
        ("DIO_STATE (UINT32)", map::DIO_STATE, 2800),
        ("DIO0_EF_READ_A (UINT32, R)", map::DIO0_EF_READ_A, 3000),
        ("LUA_RUN (UINT32)", map::LUA_RUN, 6000),
        ("LUA_SOURCE_SIZE (UINT32)", map::LUA_SOURCE_SIZE, 6012),
        (
            "LUA_SOURCE_WRITE (BYTE buffer, W)",
            map::LUA_SOURCE_WRITE,
            6014,
        ),
        ("LUA_SAVE_TO_FLASH (UINT32)", map::LUA_SAVE_TO_FLASH, 6032),
        ("LUA_RUN_DEFAULT (UINT32)", map::LUA_RUN_DEFAULT, 6100),
        ("TDAC0 (TDAC#(0:21), FLOAT32, W)", map::TDAC0, 30000),
        ("DIO0_EF_ENABLE (UINT32)", map::DIO0_EF_ENABLE, 44000),
        ("DIO0_EF_INDEX (UINT32)", map::DIO0_EF_INDEX, 44100),
        (
            "USER_RAM0_U32 (USER_RAM#(0:39)_U32)",
            map::USER_RAM0_U32,
            46100,
        ),
        ("PRODUCT_ID (FLOAT32)", map::PRODUCT_ID, 60000),
        ("FIRMWARE_VERSION (FLOAT32)", map::FIRMWARE_VERSION, 60004),
        ("SERIAL_NUMBER (UINT32)", map::SERIAL_NUMBER, 60028),
        ("USER_RAM_U32 count (0:39)", map::USER_RAM_U32_COUNT, 40),
    ];
    for (name, ours, theirs) in documented {
        assert_eq!(ours, theirs, "{name}");
    }
    assert_eq!(
        map::EF_INDEX_QUADRATURE,
        10,
        "DIO-EF index 10: quadrature in"
    );
    // The generated failsafe script carries the same numbers.
    let urdf = wmra::model::default_urdf_path();
    let m =
        wmra::model::RobotModel::load(&urdf, &wmra::model::default_sensors_path(&urdf)).unwrap();
    let hw = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("urdf/hw.toml");
    let hw = wmra::backend::hw::HwConfig::load(&hw, &m).unwrap();
    let script = wmra::backend::hw::failsafe::FailsafeScript::generate(&hw);
    for line in [
        "local HEARTBEAT = 46100",
        "local VERSION_SLOT = 46102",
        "local CENTRE_AIN = 0 ",
        "local FIRST_TDAC = 30002",
        "local SECOND_TDAC = 30000",
    ] {
        assert!(script.source.contains(line), "{line} in\n{}", script.source);
    }
    // The script follows the configuration: TDACs swapped, the centre tap moved to AIN3.
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("urdf/hw.toml"),
    )
    .unwrap()
    .replace("turn_tdac = 0", "turn_tdac = 9")
    .replace("speed_tdac = 1", "speed_tdac = 0")
    .replace("turn_tdac = 9", "turn_tdac = 1")
    .replace("centre_tap_ain = 0", "centre_tap_ain = 9")
    .replace("ir_left = 3", "ir_left = 0")
    .replace("centre_tap_ain = 9", "centre_tap_ain = 3");
    let moved =
        wmra::backend::hw::HwConfig::parse(std::path::Path::new("hw.toml"), &text, &m).unwrap();
    let other = wmra::backend::hw::failsafe::FailsafeScript::generate(&moved);
    for line in [
        "local CENTRE_AIN = 6 ",
        "local FIRST_TDAC = 30000",
        "local SECOND_TDAC = 30002",
    ] {
        assert!(other.source.contains(line), "{line} in\n{}", other.source);
    }
    assert_ne!(
        other.version, script.version,
        "the version follows the source"
    );
}
