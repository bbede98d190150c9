//! A Galil ASCII TCP server.
