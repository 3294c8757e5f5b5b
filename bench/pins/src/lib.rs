//! No code: this crate's dependencies ask for the features the whole workspace's build gives
//! them, so that `make test` reuses the units `make run` built (see its Cargo.toml).
