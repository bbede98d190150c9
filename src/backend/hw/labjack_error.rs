//! `LabJackError`: a LabJack failure, naming the device's address or register and the value at
//! fault; shared by the client ([`super::labjack`]) and its reply checks
//! ([`super::modbus_reply`]).

use std::net::SocketAddr;
use std::time::Duration;

/// A LabJack failure; each names the device's address or register and the value at fault.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LabJackError {
    /// The TCP connection to the LabJack could not be opened.
    #[error("LabJack at {addr}: cannot connect: {message}")]
    Connect {
        /// The address dialled.
        addr: SocketAddr,
        /// Why it failed.
        message: String,
    },
    /// The LabJack did not answer a request within the timeout.
    #[error("LabJack register {register}: no reply within {timeout:?}")]
    Timeout {
        /// The register requested (name and Modbus address).
        register: String,
        /// The timeout that elapsed.
        timeout: Duration,
    },
    /// The transport failed mid-request (connection closed or reset, e.g. power or cable lost).
    #[error("LabJack register {register}: connection failed: {message}")]
    Io {
        /// The register requested (name and Modbus address).
        register: String,
        /// What the transport reported.
        message: String,
    },
    /// The LabJack answered with a Modbus exception.
    #[error("LabJack register {register}: Modbus exception {code}: {message}")]
    Exception {
        /// The register requested (name and Modbus address).
        register: String,
        /// The Modbus exception code (2: illegal data address, ...).
        code: u8,
        /// The exception's meaning.
        message: String,
    },
    /// The LabJack's reply could not be decoded or did not match the request.
    #[error("LabJack register {register}: malformed reply: {detail}")]
    Malformed {
        /// The register requested (name and Modbus address).
        register: String,
        /// What was wrong with the reply.
        detail: String,
    },
    /// A configuration read back after writing it is not what was written (the device did not
    /// take it): e.g. a quadrature input that is not enabled, whose reads would still answer.
    #[error("LabJack register {register}: configured {expected}, reads back {found}")]
    NotConfigured {
        /// The register read back (name and Modbus address).
        register: String,
        /// What was written.
        expected: String,
        /// What the device reports.
        found: String,
    },
    /// PRODUCT_ID is neither 7 (T7) nor 4 (T4).
    #[error("LabJack PRODUCT_ID (60000) is {value}; expected 7 (T7) or 4 (T4)")]
    WrongProduct {
        /// The PRODUCT_ID read.
        value: f64,
    },
    /// A value (volts, channel or DIO number) was refused before anything was sent.
    #[error("LabJack register {register}: value {value} out of range {allowed}")]
    OutOfRange {
        /// The register that would have been written or read.
        register: String,
        /// The value refused.
        value: f64,
        /// The accepted range, in words.
        allowed: String,
    },
}
