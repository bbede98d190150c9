//! LabJack T7/T4 client over Modbus TCP (tokio-modbus).
