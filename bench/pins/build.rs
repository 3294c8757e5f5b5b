//! Empty: a build script makes the `[build-dependencies]` pins count for the host-side build.

fn main() {}
