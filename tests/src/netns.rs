//! Real network stacks for the zenoh tests: network namespaces joined by veth pairs, with
//! addresses in 10.77.0.0/16. Needs root and iproute2 (`ip netns`); without them a test fails
//! with a message saying so, never skips.

use std::process::Command;

/// Namespaces `a`, `b` (and `c`) joined to `a` by veth pairs; deleted on drop.
pub struct Namespaces {
    /// The plant's namespace.
    pub a: String,
    /// The controller's.
    pub b: String,
    /// A third party's, joined to `a` by its own pair.
    pub c: String,
    /// `a`'s address on the a-b pair.
    pub a_ip: String,
    /// `b`'s address on the a-b pair.
    pub b_ip: String,
    /// `a`'s address on the a-c pair.
    pub a_ip_c: String,
    /// `a`'s end of the a-b pair (set it down to cut the link).
    pub a_dev: String,
}

fn ip(args: &[&str]) -> Result<(), String> {
    let out = Command::new("ip")
        .args(args)
        .output()
        .map_err(|e| format!("`ip` could not run ({e}): iproute2 is needed"))?;
    match out.status.success() {
        true => Ok(()),
        false => Err(format!(
            "`ip {}` failed: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        )),
    }
}

/// A veth pair from `x` (address `xa`) to `y` (address `ya`), both up.
fn pair(x: &str, y: &str, devs: (&str, &str), addrs: (&str, &str)) -> Result<(), String> {
    ip(&[
        "link", "add", devs.0, "type", "veth", "peer", "name", devs.1,
    ])?;
    ip(&["link", "set", devs.0, "netns", x])?;
    ip(&["link", "set", devs.1, "netns", y])?;
    ip(&[
        "-n",
        x,
        "addr",
        "add",
        &format!("{}/24", addrs.0),
        "dev",
        devs.0,
    ])?;
    ip(&[
        "-n",
        y,
        "addr",
        "add",
        &format!("{}/24", addrs.1),
        "dev",
        devs.1,
    ])?;
    ip(&["-n", x, "link", "set", devs.0, "up"])?;
    ip(&["-n", y, "link", "set", devs.1, "up"])
}

impl Namespaces {
    /// Three fresh namespaces for this test; panics, saying why, where the host cannot.
    pub fn new(tag: &str) -> Self {
        let id = std::process::id() % 200 + 20;
        let unique = format!("{tag}{}", std::process::id());
        let ns = |s: &str| format!("hil{s}-{unique}");
        let me = Self {
            a: ns("a"),
            b: ns("b"),
            c: ns("c"),
            a_ip: format!("10.77.{id}.1"),
            b_ip: format!("10.77.{id}.2"),
            a_ip_c: format!("10.78.{id}.1"),
            a_dev: format!("hva{id}"),
        };
        if let Err(e) = me.create(id) {
            panic!(
                "network namespaces are needed for this test (root and iproute2's `ip netns`; \
                 CI runs as root): {e}"
            );
        }
        me
    }

    fn create(&self, id: u32) -> Result<(), String> {
        for n in [&self.a, &self.b, &self.c] {
            ip(&["netns", "add", n])?;
            ip(&["-n", n, "link", "set", "lo", "up"])?;
        }
        let ab = (self.a_dev.as_str(), &*format!("hvb{id}"));
        pair(&self.a, &self.b, ab, (&self.a_ip, &self.b_ip))?;
        let ac = (&*format!("hvc{id}"), &*format!("hvd{id}"));
        pair(
            &self.a,
            &self.c,
            ac,
            (&self.a_ip_c, &format!("10.78.{id}.2")),
        )
    }

    /// `ip netns exec NS` for a command prefix.
    pub fn exec(ns: &str) -> String {
        format!("ip netns exec {ns}")
    }

    /// Sets the a-b link down in `a` (true) or up again (false).
    pub fn cut(&self, down: bool) -> Result<(), String> {
        let state = if down { "down" } else { "up" };
        ip(&["-n", &self.a, "link", "set", &self.a_dev, state])
    }
}

impl Drop for Namespaces {
    fn drop(&mut self) {
        for n in [&self.a, &self.b, &self.c] {
            let _ = ip(&["netns", "del", n]);
        }
    }
}
