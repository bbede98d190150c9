//! LabJack T7/T4 client over Modbus TCP (tokio-modbus).
//!
//! [`LabJack`] is blocking: it drives tokio-modbus's synchronous TCP client, whose every request
//! is bounded by the timeout given at [`LabJack::connect`]. Register addresses and the word
//! encoding are in [`super::t7_map`]. After a [`LabJackError::Timeout`] or
//! [`LabJackError::Io`] the connection's state is unknown; drop the client and connect again.

use std::borrow::Cow;
use std::net::SocketAddr;
use std::time::Duration;

use tokio_modbus::client::sync::{self, Client as _};
use tokio_modbus::Request;

pub use super::labjack_error::LabJackError;
use super::modbus_reply::{registers_read, write_acknowledged};
use super::product::LabJackModel;
pub use super::t7_map::{f32_to_words, u32_to_words, words_to_f32, words_to_u32};
use super::t7_map::{
    register_name, AIN0, AIN_COUNT, DAC0, DAC_RANGE_V, DIO0_EF_ENABLE, DIO0_EF_INDEX,
    DIO0_EF_READ_A, EF_INDEX_QUADRATURE, FIRMWARE_VERSION, PRODUCT_ID, SERIAL_NUMBER, TDAC0,
    TDAC_RANGE_V, USER_RAM0_U32, USER_RAM_U32_COUNT,
};

/// The last LJTick-DAC output register, TDAC21 (`TDAC#(0:21)`).
const TDAC_LAST: u16 = 21;

/// What a LabJack reports about itself at connect.
#[derive(Debug, Clone, PartialEq)]
pub struct LabJackInfo {
    /// The product: 7 for a T7, 4 for a T4.
    pub product_id: u8,
    /// The product's pin table entry.
    pub model: LabJackModel,
    /// The serial number.
    pub serial: u32,
    /// The firmware version (e.g. 1.0299).
    pub firmware: f64,
}

/// A connected LabJack T7/T4; every call blocks for at most the connect timeout.
pub struct LabJack {
    ctx: sync::Context,
    info: LabJackInfo,
    timeout: Duration,
}

impl std::fmt::Debug for LabJack {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LabJack")
            .field("info", &self.info)
            .field("timeout", &self.timeout)
            .finish_non_exhaustive()
    }
}

impl LabJack {
    /// Connects to the LabJack at `addr`, bounding the connect and every later request by
    /// `timeout`, and reads PRODUCT_ID, SERIAL_NUMBER and FIRMWARE_VERSION. Anything but a T7 or
    /// a T4 is refused with [`LabJackError::WrongProduct`].
    pub fn connect(addr: SocketAddr, timeout: Duration) -> Result<LabJack, LabJackError> {
        if timeout.is_zero() {
            return Err(LabJackError::Connect {
                addr,
                message: "timeout must be positive".to_owned(),
            });
        }
        let ctx = sync::tcp::connect_with_timeout(addr, Some(timeout)).map_err(|e| {
            LabJackError::Connect {
                addr,
                message: e.to_string(),
            }
        })?;
        let mut labjack = LabJack {
            ctx,
            info: LabJackInfo {
                product_id: 0,
                model: LabJackModel::T7,
                serial: 0,
                firmware: 0.0,
            },
            timeout,
        };
        let product = labjack.read_f32(PRODUCT_ID)?;
        let whole = product.fract() == 0.0 && (0.0..=255.0).contains(&product);
        let model = whole
            .then(|| LabJackModel::from_product_id(product as u8))
            .flatten()
            .ok_or(LabJackError::WrongProduct {
                value: f64::from(product),
            })?;
        let product_id = model.pins().product_id;
        let serial = labjack.read_u32(SERIAL_NUMBER)?;
        let firmware = f64::from(labjack.read_f32(FIRMWARE_VERSION)?);
        labjack.info = LabJackInfo {
            product_id,
            model,
            serial,
            firmware,
        };
        tracing::info!(%addr, product_id, serial, firmware, "LabJack connected");
        Ok(labjack)
    }

    /// What the LabJack reported at connect.
    pub fn info(&self) -> &LabJackInfo {
        &self.info
    }

    /// Reads the analog inputs `channels` (V), in the order given, with one request spanning the
    /// lowest to the highest channel. An empty list sends nothing.
    pub fn read_ain(&mut self, channels: &[u16]) -> Result<Vec<f64>, LabJackError> {
        let (Some(&lo), Some(&hi)) = (channels.iter().min(), channels.iter().max()) else {
            return Ok(Vec::new());
        };
        if hi >= AIN_COUNT {
            return Err(LabJackError::OutOfRange {
                register: format!("AIN{hi}"),
                value: f64::from(hi),
                allowed: format!("AIN0..AIN{}", AIN_COUNT - 1),
            });
        }
        let words = self.read_words(AIN0 + 2 * lo, 2 * (hi - lo + 1))?;
        Ok(channels
            .iter()
            .map(|&ch| {
                let i = usize::from(2 * (ch - lo));
                f64::from(words_to_f32([words[i], words[i + 1]]))
            })
            .collect())
    }

    /// Sets LJTick-DAC output TDAC`channel` (0..=21; TDAC0/TDAC1 are the tick on FIO0/FIO1) to
    /// `volts`, alone in its request: the LJTick-DAC updates one DAC channel per low-level
    /// communication (LJTick-DAC user's guide), so two outputs are two requests. Non-finite
    /// values, values outside 0..10 V or a channel beyond TDAC21 are refused before anything is
    /// sent.
    pub fn write_tdac(&mut self, channel: u16, volts: f64) -> Result<(), LabJackError> {
        if channel > TDAC_LAST {
            return Err(LabJackError::OutOfRange {
                register: format!("TDAC{channel}"),
                value: f64::from(channel),
                allowed: format!("TDAC0..TDAC{TDAC_LAST}"),
            });
        }
        let address = TDAC0 + 2 * channel;
        check_volts(address, volts, TDAC_RANGE_V)?;
        self.write_words(address, &f32_to_words(volts as f32))
    }

    /// Sets the T7's own DAC0 or DAC1 (`channel` 0 or 1) to `volts`. Non-finite values or values
    /// outside 0..5 V are refused before anything is sent.
    pub fn write_dac(&mut self, channel: u16, volts: f64) -> Result<(), LabJackError> {
        if channel > 1 {
            return Err(LabJackError::OutOfRange {
                register: format!("DAC{channel}"),
                value: f64::from(channel),
                allowed: "DAC0..DAC1".to_owned(),
            });
        }
        let address = DAC0 + 2 * channel;
        check_volts(address, volts, DAC_RANGE_V)?;
        self.write_words(address, &f32_to_words(volts as f32))
    }

    /// Configures DIO `dio_a` (even) and `dio_a + 1` as a quadrature input: EF_ENABLE = 0 on
    /// both, EF_INDEX = 10 on both, then EF_ENABLE = 1 on both, and reads the setup back
    /// ([`LabJackError::NotConfigured`] if it did not take). A pair on which the product cannot
    /// read quadrature is refused before anything is sent.
    pub fn enable_quadrature(&mut self, dio_a: u16) -> Result<(), LabJackError> {
        check_quadrature_pin(self.info.model, dio_a)?;
        self.write_words(DIO0_EF_ENABLE + 2 * dio_a, &[0, 0, 0, 0])?;
        let [hi, lo] = u32_to_words(EF_INDEX_QUADRATURE);
        self.write_words(DIO0_EF_INDEX + 2 * dio_a, &[hi, lo, hi, lo])?;
        self.write_words(DIO0_EF_ENABLE + 2 * dio_a, &[0, 1, 0, 1])?;
        // A DIO-EF read answers even when the feature is off, so read the setup back.
        for (register, expected) in [
            (DIO0_EF_INDEX + 2 * dio_a, [hi, lo, hi, lo]),
            (DIO0_EF_ENABLE + 2 * dio_a, [0, 1, 0, 1]),
        ] {
            let found = self.read_words(register, 4)?;
            if found != expected {
                let pair = |w: &[u16]| {
                    format!(
                        "{} and {}",
                        words_to_u32([w[0], w[1]]),
                        words_to_u32([w[2], w[3]])
                    )
                };
                return Err(LabJackError::NotConfigured {
                    register: register_name(register),
                    expected: pair(&expected),
                    found: pair(&found),
                });
            }
        }
        Ok(())
    }

    /// Reads the signed count of the quadrature input on `dio_a` (even) and `dio_a + 1`
    /// (DIO`dio_a`_EF_READ_A as two's complement).
    pub fn read_quadrature(&mut self, dio_a: u16) -> Result<i32, LabJackError> {
        check_quadrature_pin(self.info.model, dio_a)?;
        Ok(self.read_u32(DIO0_EF_READ_A + 2 * dio_a)? as i32)
    }

    /// Writes `value` to USER_RAM`slot`_U32 (shared with scripts on the device).
    pub fn write_user_ram_u32(&mut self, slot: u16, value: u32) -> Result<(), LabJackError> {
        if slot >= USER_RAM_U32_COUNT {
            return Err(LabJackError::OutOfRange {
                register: format!("USER_RAM{slot}_U32"),
                value: f64::from(slot),
                allowed: format!("USER_RAM0_U32..USER_RAM{}_U32", USER_RAM_U32_COUNT - 1),
            });
        }
        self.write_words(USER_RAM0_U32 + 2 * slot, &u32_to_words(value))
    }

    /// Writes the UINT32 register at `address` (e.g. [`super::t7_map::LUA_RUN`]).
    pub fn write_u32(&mut self, address: u16, value: u32) -> Result<(), LabJackError> {
        self.write_words(address, &u32_to_words(value))
    }

    /// Writes `words` to the buffer register at `address` (e.g.
    /// [`super::t7_map::LUA_SOURCE_WRITE`]): every word goes into the same buffer.
    pub fn write_buffer(&mut self, address: u16, words: &[u16]) -> Result<(), LabJackError> {
        self.write_words(address, words)
    }

    /// Reads the UINT32 register at `address`.
    pub fn read_u32(&mut self, address: u16) -> Result<u32, LabJackError> {
        self.read_raw(address).map(words_to_u32)
    }

    /// Reads the 32-bit register at `address` as raw words, high word first.
    pub fn read_raw(&mut self, address: u16) -> Result<[u16; 2], LabJackError> {
        let words = self.read_words(address, 2)?;
        Ok([words[0], words[1]])
    }

    fn read_f32(&mut self, address: u16) -> Result<f32, LabJackError> {
        self.read_raw(address).map(words_to_f32)
    }

    /// Reads `count` registers from `address` (function 3), checking the reply's length.
    fn read_words(&mut self, address: u16, count: u16) -> Result<Vec<u16>, LabJackError> {
        let reply = self.ctx.call(Request::ReadHoldingRegisters(address, count));
        registers_read(address, count, reply, self.timeout)
    }

    /// Writes `words` from `address` (function 16), checking the echoed address and count.
    fn write_words(&mut self, address: u16, words: &[u16]) -> Result<(), LabJackError> {
        let reply = self.ctx.call(Request::WriteMultipleRegisters(
            address,
            Cow::Borrowed(words),
        ));
        write_acknowledged(address, words.len(), reply, self.timeout)
    }
}

/// Refuses non-finite volts or volts outside `range` for the register at `address`.
fn check_volts(address: u16, volts: f64, range: (f64, f64)) -> Result<(), LabJackError> {
    if volts.is_finite() && (range.0..=range.1).contains(&volts) {
        Ok(())
    } else {
        Err(LabJackError::OutOfRange {
            register: register_name(address),
            value: volts,
            allowed: format!("{} V..{} V", range.0, range.1),
        })
    }
}

/// Refuses a quadrature pin pair on which `model` cannot read quadrature (T7: 0/1, 2/3, 6/7).
fn check_quadrature_pin(model: LabJackModel, dio_a: u16) -> Result<(), LabJackError> {
    let pins = model.pins();
    if pins.reads_quadrature_on(dio_a) {
        Ok(())
    } else {
        Err(LabJackError::OutOfRange {
            register: format!("DIO{dio_a}_EF_INDEX"),
            value: f64::from(dio_a),
            allowed: format!(
                "the {} quadrature pairs DIO{}",
                pins.name,
                pins.quadrature_pairs_text()
            ),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn volts_outside_range_or_not_finite_are_refused() {
        assert!(check_volts(TDAC0, 0.0, TDAC_RANGE_V).is_ok());
        assert!(check_volts(TDAC0, 10.0, TDAC_RANGE_V).is_ok());
        for bad in [-0.01, 10.01, f64::NAN, f64::INFINITY] {
            let err = check_volts(TDAC0, bad, TDAC_RANGE_V).unwrap_err();
            assert!(
                matches!(&err, LabJackError::OutOfRange { register, .. } if register == "TDAC0 (30000)"),
                "{err}"
            );
        }
    }

    #[test]
    fn quadrature_pins_must_be_a_pair_the_product_reads() {
        for ok in [0, 2, 6] {
            assert!(check_quadrature_pin(LabJackModel::T7, ok).is_ok(), "{ok}");
        }
        for bad in [3, 4, 8, 20, 22] {
            let err = check_quadrature_pin(LabJackModel::T7, bad).unwrap_err();
            assert!(err.to_string().contains("0/1, 2/3 and 6/7"), "{err}");
        }
        assert!(check_quadrature_pin(LabJackModel::T4, 4).is_ok());
        assert!(check_quadrature_pin(LabJackModel::T4, 2).is_err());
    }
}
