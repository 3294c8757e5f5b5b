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

/// A veth pair from `x` (address `addrs.0`) to `y` (`addrs.1`), both up, with static neighbour
/// entries: a cut then measures the transport's recovery, not the kernel's ARP retry (a link
/// going down flushes learnt entries, and a request lost in the cut is retried only after
/// `retrans_time_ms`, 1 s, as long as the unresponsive limit).
fn pair(x: &str, y: &str, devs: (&str, &str), addrs: (&str, &str)) -> Result<(), String> {
    let macs = (mac(addrs.0), mac(addrs.1));
    ip(&[
        "link", "add", devs.0, "address", &macs.0, "type", "veth", "peer", "name", devs.1,
        "address", &macs.1,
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
    ip(&["-n", y, "link", "set", devs.1, "up"])?;
    for (ns, dev, peer, lladdr) in [(x, devs.0, addrs.1, &macs.1), (y, devs.1, addrs.0, &macs.0)] {
        ip(&[
            "-n",
            ns,
            "neigh",
            "replace",
            peer,
            "lladdr",
            lladdr,
            "dev",
            dev,
            "nud",
            "permanent",
        ])?;
    }
    Ok(())
}

/// A locally administered MAC address derived from an IPv4 address.
fn mac(ipv4: &str) -> String {
    let octets: Vec<u8> = ipv4.split('.').filter_map(|o| o.parse().ok()).collect();
    let hex: Vec<String> = octets.iter().map(|o| format!("{o:02x}")).collect();
    format!("02:00:{}", hex.join(":"))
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

    /// Sets the a-b link down in `a` for `length`, then up again, returning how long the cut
    /// took in all. The three steps run in one shell under SCHED_FIFO, so a loaded host does
    /// not stretch the cut by delaying the `ip` that ends it.
    pub fn cut_for(&self, length: std::time::Duration) -> Result<std::time::Duration, String> {
        let link = |state: &str| format!("ip -n {} link set {} {state}", self.a, self.a_dev);
        // `link set down` flushes even static neighbour entries (a pulled cable, a carrier
        // loss, keeps them): put `a`'s back.
        let neigh = format!(
            "ip -n {} neigh replace {} lladdr {} dev {} nud permanent",
            self.a,
            self.b_ip,
            mac(&self.b_ip),
            self.a_dev
        );
        let script = format!(
            "{} && sleep {} ; {} ; {neigh}",
            link("down"),
            length.as_secs_f64(),
            link("up")
        );
        let started = std::time::Instant::now();
        let out = Command::new("chrt")
            .args(["-f", "20", "sh", "-c", &script])
            .output()
            .map_err(|e| format!("`chrt` could not run ({e}): util-linux is needed"))?;
        match out.status.success() {
            true => Ok(started.elapsed()),
            false => Err(format!(
                "`{script}` failed: {}",
                String::from_utf8_lossy(&out.stderr).trim()
            )),
        }
    }
}

impl Drop for Namespaces {
    fn drop(&mut self) {
        for n in [&self.a, &self.b, &self.c] {
            let _ = ip(&["netns", "del", n]);
        }
    }
}
