//! The two processes of a run: their commands (the built-in, a foreign, a remote or a
//! `--controller-via` controller; the plant), their supervision until the plant ends, and the
//! controller's end after it (a stop request, then SIGKILL to its group).

use super::*;

pub(super) fn wait_child(child: &mut Child, limit: Duration) -> Option<ExitStatus> {
    let start = Instant::now();
    loop {
        if let Ok(Some(status)) = child.try_wait() {
            return Some(status);
        }
        if start.elapsed() >= limit {
            return None;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

pub(super) fn interrupt(child: &Child) {
    // SAFETY: plain kill(2) on our own child's pid.
    unsafe {
        libc::kill(child.id() as libc::pid_t, libc::SIGINT);
    }
}

/// SIGINT to the process group a foreign controller leads (it and what it started).
pub(super) fn interrupt_group(child: &Child) {
    // SAFETY: kill(2) on the group our own child leads (spawned with process_group(0)).
    unsafe {
        libc::kill(-(child.id() as libc::pid_t), libc::SIGINT);
    }
}

/// The child gets SIGTERM when `hil` dies (PR_SET_PDEATHSIG), so no child outlives its run.
pub(super) fn die_with_parent(command: &mut Command) -> &mut Command {
    let parent = std::process::id() as libc::pid_t;
    // SAFETY: prctl, getppid and raise are async-signal-safe; nothing is allocated.
    unsafe {
        command.pre_exec(move || {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            if libc::getppid() != parent {
                libc::raise(libc::SIGTERM);
            }
            Ok(())
        })
    }
}

pub(super) fn children(
    options: &RunOptions,
    run: &Claimed,
    resolved: &ResolvedScenario,
    scenario_arg: &str,
) -> Result<Children, RunError> {
    let out = run.dir.path();
    let stderr = || match options.quiet {
        true => Stdio::null(),
        false => Stdio::inherit(),
    };
    let secret = credentials::has_secret(options.net.as_ref());
    let controller_path = out.join("controller-config.json");
    write_config(
        &controller_path,
        &controller_config(options, run, resolved),
        secret,
    )?;
    let mut controller = match (&options.controller_cmd, &options.controller_via) {
        _ if options.remote_controller => remote_controller(options, run, &controller_path),
        (Some(cmd), _) => foreign_controller(cmd, options, run, resolved)?,
        (None, Some(prefix)) => {
            let line = format!(
                "{prefix} {} --config {}",
                shell_quoted(&sibling("controller")?.display().to_string()),
                shell_quoted(&controller_path.display().to_string())
            );
            let mut controller = Command::new("sh");
            controller.arg("-c").arg(line).process_group(0);
            controller
        }
        (None, None) => {
            let mut controller = Command::new(sibling("controller")?);
            controller.arg("--config").arg(&controller_path);
            controller
        }
    };
    let plant_path = out.join("plant-config.json");
    write_config(
        &plant_path,
        &plant_config(options, run, scenario_arg),
        secret,
    )?;
    let mut plant = Command::new(sibling("plant-sim")?);
    plant.arg("--config").arg(&plant_path);
    die_with_parent(&mut plant)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(stderr());
    die_with_parent(&mut controller).stdin(Stdio::null());
    if options.controller_cmd.is_none() {
        controller.stdout(Stdio::null()).stderr(stderr());
    }
    Ok(Children {
        controller,
        plant,
        foreign: options.controller_cmd.is_some(),
        group: options.controller_cmd.is_some()
            || options.controller_via.is_some()
            || options.remote_controller,
    })
}

/// zenoh: the endpoints the controller connects to (none over iceoryx2).
fn controller_endpoints(options: &RunOptions) -> Vec<String> {
    let id = options.controller_identity.as_ref();
    options
        .net
        .as_ref()
        .map(|n| controller_session(n, &options.controller_connect, id).connect)
        .unwrap_or_default()
}

/// `--controller remote`: no controller process, only a stand-in that says what to start on
/// the controller's host and waits (it ends with the run).
pub(super) fn remote_controller(options: &RunOptions, run: &Claimed, config: &Path) -> Command {
    let connect = controller_endpoints(options);
    let transport = match connect.is_empty() {
        true => String::new(),
        false => format!(
            " --transport zenoh --connect {}",
            connect.join(" --connect ")
        ),
    };
    let namespace = iceoryx2_config(options).map_or_else(String::new, |file| {
        format!(
            " (a foreign controller loads the iceoryx2 configuration {}: {}={} before it)",
            file.display(),
            hil_common::ipc_root::CONFIG_ENV,
            file.display()
        )
    });
    let message = format!(
        "hil: waiting up to {REMOTE_STARTUP_S} s for the controller; on its host run: \
         controller --config {} --run-id {} --report {}{transport}{namespace}",
        config.display(),
        run.run_id,
        run.dir.path().join("controller.json").display()
    );
    let mut stand_in = Command::new("sh");
    stand_in
        .arg("-c")
        .arg(format!(
            "echo {} >&2; trap 'exit 0' INT TERM; while :; do sleep 1; done",
            shell_quoted(&message)
        ))
        .process_group(0);
    stand_in
}

/// The iceoryx2 configuration file a controller must load to meet the plant (docs/wire.md):
/// this user's private namespace, or what `HIL_IOX2_CONFIG` names; None over zenoh or for
/// iceoryx2's shared default.
pub(super) fn iceoryx2_config(options: &RunOptions) -> Option<PathBuf> {
    match options.net {
        Some(_) => None,
        None => hil_common::ipc_root::root().ok()?.file.clone(),
    }
}

/// `s` in single quotes for `sh -c`.
pub(super) fn shell_quoted(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}

/// Writes a run config, owner-only when it carries a password.
pub(super) fn write_config(
    path: &Path,
    config: &impl serde::Serialize,
    secret: bool,
) -> Result<(), RunError> {
    let text = serde_json::to_string_pretty(config).expect("run config serializes");
    let write = match secret {
        true => files::write_private,
        false => files::write_atomic,
    };
    write(path, text.as_bytes()).map_err(io(format!("write {}", path.display())))
}

/// The user's controller: `sh -c CMD` in a process group of its own (a stop is sent to the
/// group), told the run through its environment, its stdout and stderr in controller.log.
pub(super) fn foreign_controller(
    cmd: &str,
    options: &RunOptions,
    run: &Claimed,
    resolved: &ResolvedScenario,
) -> Result<Command, RunError> {
    let log_path = run.dir.path().join("controller.log");
    let log =
        std::fs::File::create(&log_path).map_err(io(format!("create {}", log_path.display())))?;
    let log_err = log.try_clone().map_err(io("duplicate controller.log"))?;
    let services = link::Services::new(&run.run_id);
    let period_s = options.period_s.unwrap_or(resolved.scenario.run.period_s);
    let mut command = Command::new("sh");
    command
        .arg("-c")
        .arg(cmd)
        // Its own process group, so a stop reaches every process the command starts.
        .process_group(0)
        .env("HIL_RUN_ID", &run.run_id)
        .env("HIL_ABI_VERSION", link::ABI_VERSION.to_string())
        .env("HIL_SAMPLE_SERVICE", &services.sample)
        .env("HIL_COMMAND_SERVICE", &services.command)
        .env("HIL_WAKE_SERVICE", &services.wake)
        .env("HIL_INFO_SERVICE", &services.info)
        .env("HIL_WAKE", options.wake.name())
        .env(
            "HIL_MODE",
            if options.lockstep {
                "lockstep"
            } else {
                "real-time"
            },
        )
        .env("HIL_PERIOD_S", format!("{period_s:e}"))
        .env("HIL_STATES", resolved.state_names().join(","))
        .env("HIL_RUN_DIR", run.dir.path())
        .env(
            "HIL_CONTROLLER_CONFIG",
            run.dir.path().join("controller-config.json"),
        )
        .env(
            "HIL_TRANSPORT",
            match options.net {
                Some(_) => "zenoh",
                None => "iceoryx2",
            },
        )
        .env("HIL_ZENOH_CONNECT", controller_endpoints(options).join(","))
        .stdout(log)
        .stderr(log_err);
    if let Some(file) = iceoryx2_config(options) {
        command.env(hil_common::ipc_root::CONFIG_ENV, file);
    }
    if let Some(u) = options.net.as_ref().and_then(|n| n.user_password.as_ref()) {
        command
            .env("HIL_ZENOH_USER", &u.user)
            .env("HIL_ZENOH_PASSWORD", &u.password);
    }
    let defence = foreign_defence(options);
    if let Some(cpu) = defence.cpu {
        command.env("HIL_CPU", cpu.to_string());
    }
    if let Some(p) = defence.rt_priority {
        command.env("HIL_RT_PRIORITY", p.to_string());
    }
    if defence.cpu.is_some() || defence.rt_priority.is_some() {
        // SAFETY: between fork and exec only async-signal-safe calls: sched_setaffinity on a
        // stack cpu_set_t and sched_setscheduler on a stack parameter block; nothing allocates.
        // A refusal is not fatal: the parent reads back what the process got.
        unsafe {
            command.pre_exec(move || {
                if let Some(cpu) = defence.cpu {
                    let _ = hil_common::realtime::set_affinity(cpu);
                }
                if let Some(p) = defence.rt_priority {
                    let _ = hil_common::sched::set_fifo(p);
                }
                Ok(())
            })
        };
    }
    Ok(command)
}

/// What `--cpus` and `--rt-priority` ask of a `--controller-cmd` process group (its children
/// inherit both).
pub(super) fn foreign_defence(options: &RunOptions) -> hil_common::realtime::Defence {
    hil_common::realtime::Defence {
        cpu: options.cpus.map(|c| c[1]),
        rt_priority: options.rt_priority,
        lock_memory: false,
    }
}

/// A foreign controller's realtime entry: what the kernel says its process got of `--cpus`
/// and `--rt-priority`, read just after it started.
pub(super) fn foreign_realtime(
    options: &RunOptions,
    pid: Option<u32>,
) -> Option<hil_common::realtime::Applied> {
    let pid = i32::try_from(pid?).ok()?;
    options.controller_cmd.as_ref()?;
    Some(foreign_defence(options).observed(pid))
}

/// The last `lines` lines of a foreign controller's log, for a failure message.
pub(super) fn log_tail(run: &Claimed, lines: usize) -> Option<String> {
    let text = std::fs::read_to_string(run.dir.path().join("controller.log")).ok()?;
    let tail: Vec<&str> = text.lines().rev().take(lines).collect();
    let tail: Vec<&str> = tail.into_iter().rev().collect();
    (!tail.is_empty()).then(|| tail.join(" | "))
}

/// Runs both children until the plant exits, passing a stop request on; returns both statuses.
/// How the two processes ended, and what a foreign controller got of `--cpus` and
/// `--rt-priority` (read back as it started).
pub(super) struct Supervised {
    pub(super) plant: ExitStatus,
    pub(super) controller: Option<ExitStatus>,
    pub(super) foreign_realtime: Option<hil_common::realtime::Applied>,
    /// A foreign controller ended before the plant's first row: the plant was stopped.
    pub(super) exited_before_start: Option<ExitStatus>,
    /// How the controller ended, in words ([`end_controller`]).
    pub(super) controller_end: String,
}

/// How long a controller gets to end after a stop request before it is killed.
pub(super) const STOP_GRACE: Duration = Duration::from_secs(2);

/// Ends the controller once the plant has: it may end on its own within `grace` (the plant's
/// end sample reached it), else it is sent a stop request, and after [`STOP_GRACE`] killed,
/// its whole process group when it has one (`--controller-cmd`, `--controller-via`: a process
/// it started would outlive it otherwise). Returns its status and how it ended.
pub(super) fn end_controller(
    controller: &mut Child,
    grace: Duration,
    group: bool,
) -> (Option<ExitStatus>, String) {
    if let Some(status) = wait_child(controller, grace) {
        return (Some(status), format!("exited ({})", ended(&status)));
    }
    let waited = grace.as_secs_f64();
    match group {
        true => interrupt_group(controller),
        false => interrupt(controller),
    }
    if let Some(status) = wait_child(controller, STOP_GRACE) {
        let how = format!(
            "ended by hil: stopped (SIGINT) {waited} s after the plant ended ({})",
            ended(&status)
        );
        return (Some(status), how);
    }
    if group {
        // SAFETY: kill(2) on the group our own child leads (spawned with process_group(0)).
        unsafe { libc::kill(-(controller.id() as libc::pid_t), libc::SIGKILL) };
    }
    let _ = controller.kill();
    let status = controller.wait().ok();
    let whom = if group { "its process group" } else { "it" };
    let how = format!(
        "ended by hil: killed {whom} (SIGKILL) {} s after the plant ended, a stop request \
         unanswered",
        waited + STOP_GRACE.as_secs_f64()
    );
    (status, how)
}

/// How long a plant may go on waiting after a foreign controller ended before the first row.
pub(super) const EXITED_GRACE: Duration = Duration::from_millis(500);

pub(super) fn supervise(
    children: Children,
    options: &RunOptions,
    run: &Claimed,
) -> Result<Supervised, RunError> {
    let Children {
        controller: mut controller_cmd,
        plant: mut plant_cmd,
        foreign,
        group,
    } = children;
    let stop_controller = if group { interrupt_group } else { interrupt };
    let mut controller = controller_cmd
        .spawn()
        .map_err(io(format!("start {:?}", controller_cmd.get_program())))?;
    let foreign_realtime = foreign_realtime(options, Some(controller.id()));
    let mut plant = match plant_cmd.spawn() {
        Ok(p) => p,
        Err(e) => {
            let _ = controller.kill();
            let _ = controller.wait();
            return Err(io(format!("start {:?}", plant_cmd.get_program()))(e));
        }
    };
    let mut forwarded = false;
    let mut controller_early: Option<(ExitStatus, Instant)> = None;
    let mut exited_before_start = None;
    let plant_status = loop {
        if let Ok(Some(status)) = plant.try_wait() {
            break status;
        }
        if signals::stop_requested() && !forwarded {
            interrupt(&plant);
            stop_controller(&controller);
            forwarded = true;
        }
        if controller_early.is_none() {
            controller_early = controller
                .try_wait()
                .ok()
                .flatten()
                .map(|s| (s, Instant::now()));
            let refused =
                controller_early.is_some_and(|(s, _)| s.code() == Some(i32::from(exit::BAD_INPUT)));
            if refused && !foreign {
                // The controller refused its configuration: no run can follow, stop waiting.
                interrupt(&plant);
            }
        }
        if let Some((status, at)) = controller_early {
            // A foreign controller that ended before the loop began (a refused handshake, a
            // crash at start): the plant would wait its whole startup timeout for nothing.
            let waiting = foreign && exited_before_start.is_none() && at.elapsed() >= EXITED_GRACE;
            if waiting && !has_rows(&run.dir.path().join("trajectory.csv")) {
                interrupt(&plant);
                exited_before_start = Some(status);
            }
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    // A foreign command's exit codes are its own: its run is reported, with its log.
    let early = controller_early.map(|(s, _)| s);
    if !foreign && early.is_some_and(|s| s.code() == Some(i32::from(exit::BAD_INPUT))) {
        return Err(RunError::ControllerRejectedInput);
    }
    // A plant that ended before its first row (a refused input, an FMU that cannot load) sent
    // no end sample: the controller is still waiting for the plant, so stop it at once.
    let grace = match has_rows(&run.dir.path().join("trajectory.csv")) {
        true => Duration::from_secs(3),
        false => Duration::ZERO,
    };
    let (controller_status, controller_end) = end_controller(&mut controller, grace, group);
    Ok(Supervised {
        plant: plant_status,
        controller: controller_status,
        controller_end,
        foreign_realtime,
        exited_before_start,
    })
}

/// Whether trajectory.csv holds a row after its tag line and header.
pub(super) fn has_rows(csv: &Path) -> bool {
    use std::io::BufRead;
    std::fs::File::open(csv)
        .map(|f| std::io::BufReader::new(f).lines().take(3).count() == 3)
        .unwrap_or(false)
}

/// How a child ended, in words.
pub(super) fn ended(status: &ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(code), _) => format!("exit code {code}"),
        (None, Some(sig)) => format!("signal {sig}, {}", plant_sim::plant_end::signal_name(sig)),
        _ => "an unknown status".into(),
    }
}
