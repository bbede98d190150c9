//! A LabJack T7 Modbus TCP server with the T7 register map (tokio-modbus server).
