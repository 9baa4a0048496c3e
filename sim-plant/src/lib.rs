//! Simulated robot.
