//! Zenoh session set-up shared by wmr-slip processes.
