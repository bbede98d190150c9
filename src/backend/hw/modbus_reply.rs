//! Judging what tokio-modbus decoded from the LabJack's reply: the registers of a read, the
//! acknowledgement of a write, or the error naming the register. Pure functions of the decoded
//! reply, shared by the client ([`super::labjack`]) and the fuzz targets.

use std::io;
use std::time::Duration;

use tokio_modbus::Response;

use super::labjack_error::LabJackError;
use super::t7_map::register_name;

/// The `count` registers read from `address` (function 3), or the error: a Modbus exception,
/// an undecodable reply, a reply of another kind or length, a timeout (`timeout` is the one in
/// force, for the message) or a lost connection.
pub fn registers_read(
    address: u16,
    count: u16,
    reply: tokio_modbus::Result<Response>,
    timeout: Duration,
) -> Result<Vec<u16>, LabJackError> {
    match check(address, reply, timeout)? {
        Response::ReadHoldingRegisters(words) if words.len() == usize::from(count) => Ok(words),
        Response::ReadHoldingRegisters(words) => Err(LabJackError::Malformed {
            register: register_name(address),
            detail: format!("asked for {count} registers, got {}", words.len()),
        }),
        other => Err(unexpected(address, &other)),
    }
}

/// Whether the write of `count` registers at `address` (function 16) was acknowledged with the
/// same address and count; the error as [`registers_read`]'s otherwise.
pub fn write_acknowledged(
    address: u16,
    count: usize,
    reply: tokio_modbus::Result<Response>,
    timeout: Duration,
) -> Result<(), LabJackError> {
    match check(address, reply, timeout)? {
        Response::WriteMultipleRegisters(a, n) if a == address && usize::from(n) == count => Ok(()),
        Response::WriteMultipleRegisters(a, n) => Err(LabJackError::Malformed {
            register: register_name(address),
            detail: format!("wrote {count} registers at {address}, reply acknowledged {n} at {a}"),
        }),
        other => Err(unexpected(address, &other)),
    }
}

/// Maps a tokio-modbus result to a response or an error naming the register.
fn check(
    address: u16,
    reply: tokio_modbus::Result<Response>,
    timeout: Duration,
) -> Result<Response, LabJackError> {
    let register = register_name(address);
    match reply {
        Ok(Ok(response)) => Ok(response),
        Ok(Err(code)) => Err(LabJackError::Exception {
            register,
            code: u8::from(code),
            message: exception_text(u8::from(code)).to_owned(),
        }),
        Err(tokio_modbus::Error::Protocol(e)) => Err(LabJackError::Malformed {
            register,
            detail: e.to_string(),
        }),
        Err(tokio_modbus::Error::Transport(e)) => Err(match e.kind() {
            io::ErrorKind::TimedOut => LabJackError::Timeout { register, timeout },
            io::ErrorKind::InvalidData => LabJackError::Malformed {
                register,
                detail: e.to_string(),
            },
            // Raised while decoding a complete frame whose PDU is cut short (a closed
            // socket is reported differently, below).
            io::ErrorKind::UnexpectedEof => LabJackError::Malformed {
                register,
                detail: format!("reply too short: {e}"),
            },
            // tokio-modbus reports a socket closed by the device as whatever the last OS
            // error was (often unrelated), so say plainly that the connection is gone.
            _ => LabJackError::Io {
                register,
                message: format!("connection lost (transport reported: {e})"),
            },
        }),
    }
}

/// The error for a well-formed reply of the wrong kind.
fn unexpected(address: u16, response: &Response) -> LabJackError {
    LabJackError::Malformed {
        register: register_name(address),
        detail: format!("unexpected reply {response:?}"),
    }
}

/// The meaning of a Modbus exception code.
fn exception_text(code: u8) -> &'static str {
    match code {
        1 => "illegal function",
        2 => "illegal data address",
        3 => "illegal data value",
        4 => "server device failure",
        5 => "acknowledge",
        6 => "server device busy",
        8 => "memory parity error",
        10 => "gateway path unavailable",
        11 => "gateway target device failed to respond",
        _ => "unknown exception",
    }
}
