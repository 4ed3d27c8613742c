//! Shipped models.
#![no_std]
