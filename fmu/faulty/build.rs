//! Compiles pendulum-fmu's sources with fault injection on.
fn main() {
    println!("cargo::rustc-cfg=fault_injection");
}
