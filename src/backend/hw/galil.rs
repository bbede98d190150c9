//! Galil motion controller client over its ASCII TCP protocol.
