//! wmr-slip controller service.
