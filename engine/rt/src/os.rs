//! The real-time system calls the loop needs: CLOCK_MONOTONIC, absolute sleeps, timer slack,
//! SCHED_FIFO, mlockall, CPU affinity, the helper threads' settings and CPU time. Thin safe
//! wrappers over `libc`; every `unsafe` block says why it is sound.
#![allow(unsafe_code)]

use std::io;

/// CLOCK_MONOTONIC now, ns.
#[inline]
pub fn now_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Sleeps until CLOCK_MONOTONIC reaches `deadline_ns` (TIMER_ABSTIME), retrying on EINTR.
#[inline]
pub fn sleep_until(deadline_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
    };
    loop {
        // SAFETY: `ts` is a valid timespec; with TIMER_ABSTIME the remainder pointer may be null.
        let r = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                std::ptr::null_mut(),
            )
        };
        if r != libc::EINTR {
            return;
        }
    }
}

/// Real-time settings of a loop thread (and its process, for mlockall).
///
/// The timer slack is on by default at 1 ns: Linux gives every non-real-time thread 50 µs of
/// slack, by which it may defer a timer to merge wake-ups, and that slack, not the scheduler,
/// was most of armloop's wake-up lateness (README, "The loop at the machine's limit").
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct RtOptions {
    /// SCHED_FIFO priority (1–99); None: leave the scheduler alone.
    pub fifo_priority: Option<i32>,
    /// Lock all current and future pages in memory.
    pub mlockall: bool,
    /// Pin the calling thread to this CPU.
    pub cpu: Option<usize>,
    /// Fail instead of warning when a setting is not permitted.
    pub strict: bool,
    /// Timer slack of the thread, ns (`PR_SET_TIMERSLACK`); None: the kernel's default (50 µs).
    pub timer_slack_ns: Option<u64>,
}

impl Default for RtOptions {
    fn default() -> Self {
        Self {
            fifo_priority: None,
            mlockall: false,
            cpu: None,
            strict: false,
            timer_slack_ns: Some(1),
        }
    }
}

impl RtOptions {
    /// The settings in one line, for reports: `slack 1 ns, SCHED_OTHER, CPU 0`.
    pub fn describe(&self) -> String {
        let mut parts = vec![match self.timer_slack_ns {
            Some(ns) => format!("timer slack {ns} ns"),
            None => "default timer slack (50 µs)".to_string(),
        }];
        parts.push(match self.fifo_priority {
            Some(p) => format!("SCHED_FIFO {p}"),
            None => "SCHED_OTHER".to_string(),
        });
        if self.mlockall {
            parts.push("mlockall".into());
        }
        parts.push(match self.cpu {
            Some(c) => format!("CPU {c}"),
            None => "unpinned".to_string(),
        });
        parts.join(", ")
    }
}

/// A real-time setting the system refused under `strict`.
#[derive(Debug)]
pub struct SettingError {
    /// The setting (`SCHED_FIFO priority 80`).
    pub setting: String,
    /// What the system said.
    pub source: io::Error,
}

impl std::fmt::Display for SettingError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.setting, self.source)
    }
}

impl std::error::Error for SettingError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        Some(&self.source)
    }
}

fn outcome(what: &str, r: io::Result<()>, strict: bool) -> Result<Vec<String>, SettingError> {
    match r {
        Ok(()) => Ok(Vec::new()),
        Err(source) if strict => Err(SettingError {
            setting: what.to_string(),
            source,
        }),
        Err(e) => Ok(vec![format!("warning: {what} not applied: {e}")]),
    }
}

/// Applies `opts` to the calling thread (and process, for mlockall). Returns the warnings for
/// settings that were not permitted, or an error for the first one under `strict`.
pub fn apply(opts: &RtOptions) -> Result<Vec<String>, SettingError> {
    let mut warnings = Vec::new();
    if let Some(ns) = opts.timer_slack_ns {
        warnings.extend(outcome(
            &format!("timer slack {ns} ns"),
            set_timer_slack(ns),
            opts.strict,
        )?);
    }
    if let Some(cpu) = opts.cpu {
        warnings.extend(outcome(
            &format!("CPU affinity {cpu}"),
            pin_to_cpu(cpu),
            opts.strict,
        )?);
    }
    if opts.mlockall {
        warnings.extend(outcome("mlockall", lock_memory(), opts.strict)?);
    }
    if let Some(p) = opts.fifo_priority {
        warnings.extend(outcome(
            &format!("SCHED_FIFO priority {p}"),
            set_fifo(p),
            opts.strict,
        )?);
    }
    Ok(warnings)
}

/// Pins the calling thread to one CPU.
pub fn pin_to_cpu(cpu: usize) -> io::Result<()> {
    if cpu >= libc::CPU_SETSIZE as usize {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            "CPU index out of range",
        ));
    }
    // SAFETY: cpu_set_t is plain data, valid when zeroed; CPU_SET writes within the set since
    // cpu < CPU_SETSIZE; sched_setaffinity reads exactly size_of::<cpu_set_t>() bytes.
    let r = unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
    };
    if r == 0 {
        Ok(())
    } else {
        Err(io::Error::last_os_error())
    }
}

/// Sets the calling thread's timer slack (`prctl(PR_SET_TIMERSLACK)`), ns; at least 1 (0 would
/// restore the default).
pub fn set_timer_slack(ns: u64) -> io::Result<()> {
    let ns = libc::c_ulong::try_from(ns.max(1)).unwrap_or(libc::c_ulong::MAX);
    // SAFETY: PR_SET_TIMERSLACK takes an integer argument and touches no memory of ours.
    let r = unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, ns, 0, 0, 0) };
    if r == 0 {
        Ok(())
    } else {
        Err(io::Error::last_os_error())
    }
}

/// The calling thread's timer slack, ns.
pub fn timer_slack() -> u64 {
    // SAFETY: PR_GET_TIMERSLACK takes no pointer and returns the slack.
    let r = unsafe { libc::prctl(libc::PR_GET_TIMERSLACK, 0, 0, 0, 0) };
    r.max(0) as u64
}

/// The calling thread's scheduling policy (`SCHED_OTHER` = 0, `SCHED_FIFO` = 1, …).
pub fn scheduler() -> i32 {
    // SAFETY: sched_getscheduler takes a pid (0: the caller) and touches no memory of ours.
    unsafe { libc::sched_getscheduler(0) }
}

/// The CPUs the calling thread may run on.
pub fn affinity() -> Vec<usize> {
    // SAFETY: cpu_set_t is plain data, valid when zeroed; sched_getaffinity writes at most
    // size_of::<cpu_set_t>() bytes into it; CPU_ISSET reads within it for i < CPU_SETSIZE.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) != 0 {
            return Vec::new();
        }
        (0..libc::CPU_SETSIZE as usize)
            .filter(|&i| libc::CPU_ISSET(i, &set))
            .collect()
    }
}

/// Settings for a helper thread (the log writer): SCHED_IDLE, which the kernel runs only
/// when a CPU has nothing else to run and preempts at once for any other thread, so that it
/// cannot delay a loop on whichever CPU it lands (with a loop on each of two CPUs there is no
/// CPU of its own to give it; it runs in the loops' idle time). Falls back to nice 19 where
/// SCHED_IDLE is refused. Call it from the helper itself, created before the loop thread takes
/// its real-time settings (so that it inherits none of them, and no pinning). Returns what it
/// could not apply.
pub fn helper_thread() -> Vec<String> {
    let mut warnings = Vec::new();
    // SAFETY: sched_param is plain data; SCHED_IDLE requires priority 0; pid 0 is the caller.
    let r = unsafe {
        let param = libc::sched_param { sched_priority: 0 };
        libc::sched_setscheduler(0, libc::SCHED_IDLE, &param)
    };
    if r != 0 {
        warnings.push(format!("helper SCHED_IDLE: {}", io::Error::last_os_error()));
        // SAFETY: gettid has no arguments; setpriority takes integers. On Linux PRIO_PROCESS
        // with a thread id sets that thread's nice value.
        let r = unsafe {
            let tid = libc::syscall(libc::SYS_gettid) as libc::id_t;
            libc::setpriority(libc::PRIO_PROCESS, tid, 19)
        };
        if r != 0 {
            warnings.push(format!("helper nice 19: {}", io::Error::last_os_error()));
        }
    }
    warnings
}

/// The calling thread's settings as the kernel reports them back (timer slack, policy and
/// priority, CPUs, locked memory), in the form of [`RtOptions::describe`].
pub fn applied() -> String {
    let mut parts = vec![format!("timer slack {} ns", timer_slack())];
    let policy = scheduler();
    // SAFETY: sched_param is plain data; sched_getparam fills it for pid 0, the caller.
    let prio = unsafe {
        let mut p = libc::sched_param { sched_priority: 0 };
        libc::sched_getparam(0, &mut p);
        p.sched_priority
    };
    parts.push(match policy {
        libc::SCHED_FIFO => format!("SCHED_FIFO {prio}"),
        libc::SCHED_RR => format!("SCHED_RR {prio}"),
        libc::SCHED_OTHER => "SCHED_OTHER".to_string(),
        libc::SCHED_IDLE => "SCHED_IDLE".to_string(),
        libc::SCHED_BATCH => "SCHED_BATCH".to_string(),
        p => format!("policy {p}"),
    });
    let locked = std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|st| {
            let l = st.lines().find(|l| l.starts_with("VmLck:"))?.to_string();
            l.split_whitespace().nth(1)?.parse::<u64>().ok()
        })
        .unwrap_or(0);
    if locked > 0 {
        parts.push(format!("mlockall ({locked} kB locked)"));
    }
    let cpus = affinity();
    parts.push(if cpus.len() == 1 {
        format!("CPU {}", cpus[0])
    } else if cpus.len() == self::cpus() {
        "unpinned".to_string()
    } else {
        format!("CPUs {cpus:?}")
    });
    parts.join(", ")
}

/// Applies `opts` to the calling thread (see [`apply`]) and prints each refused setting as
/// `who: warning`; returns the warnings for the report.
pub fn apply_reporting(who: &str, opts: &RtOptions) -> Result<Vec<String>, SettingError> {
    let warnings = apply(opts)?;
    for w in &warnings {
        eprintln!("{who}: {w}");
    }
    Ok(warnings)
}

/// Pins the calling thread to a set of CPUs.
pub fn pin_to_cpus(cpus: &[usize]) -> io::Result<()> {
    if cpus.iter().any(|&c| c >= libc::CPU_SETSIZE as usize) {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            "CPU index out of range",
        ));
    }
    // SAFETY: as in `pin_to_cpu`, for each index below CPU_SETSIZE.
    let r = unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        for &c in cpus {
            libc::CPU_SET(c, &mut set);
        }
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
    };
    if r == 0 {
        Ok(())
    } else {
        Err(io::Error::last_os_error())
    }
}

/// Voluntary and involuntary context switches of the calling thread so far
/// (`/proc/thread-self/status`); reads a file, so not for the loop's ticks.
pub fn context_switches() -> Option<(u64, u64)> {
    let status = std::fs::read_to_string("/proc/thread-self/status").ok()?;
    let field = |name: &str| -> Option<u64> {
        let line = status.lines().find(|l| l.starts_with(name))?;
        line.split_whitespace().nth(1)?.parse().ok()
    };
    Some((
        field("voluntary_ctxt_switches:")?,
        field("nonvoluntary_ctxt_switches:")?,
    ))
}

/// The kernel's real-time throttle: (`sched_rt_runtime_us`, `sched_rt_period_us`); a runtime
/// of -1 means no throttle.
pub fn rt_throttle() -> Option<(i64, i64)> {
    let read = |f: &str| -> Option<i64> {
        std::fs::read_to_string(format!("/proc/sys/kernel/{f}"))
            .ok()?
            .trim()
            .parse()
            .ok()
    };
    Some((read("sched_rt_runtime_us")?, read("sched_rt_period_us")?))
}

/// A warning for a thread that will busy-wait without end under SCHED_FIFO while the kernel
/// throttles real-time threads: each period it is stopped for what exceeds the runtime (on a
/// default kernel 50 ms of each second), which a loop sees as an outage.
pub fn throttle_warning(opts: &RtOptions) -> Option<String> {
    opts.fifo_priority?;
    match rt_throttle()? {
        (runtime, period) if runtime >= 0 && runtime < period => Some(format!(
            "a busy-waiting SCHED_FIFO thread is throttled for {} ms of every {} ms \
             (/proc/sys/kernel/sched_rt_runtime_us = {runtime}): expect an outage a period; \
             set it to -1, or use the hybrid wait",
            (period - runtime) / 1000,
            period / 1000
        )),
        _ => None,
    }
}

/// Waits until `fd` is readable or `timeout_ns` passed (`poll(2)`); true when readable.
pub fn wait_readable(fd: std::os::fd::RawFd, timeout_ns: u64) -> io::Result<bool> {
    let mut p = libc::pollfd {
        fd,
        events: libc::POLLIN,
        revents: 0,
    };
    let ms = libc::c_int::try_from(timeout_ns.div_ceil(1_000_000)).unwrap_or(libc::c_int::MAX);
    // SAFETY: `p` is one valid pollfd that outlives the call, and nfds is 1.
    let r = unsafe { libc::poll(&mut p, 1, ms) };
    match r {
        r if r > 0 => Ok(true),
        0 => Ok(false),
        _ => {
            let e = io::Error::last_os_error();
            if e.kind() == io::ErrorKind::Interrupted {
                Ok(false)
            } else {
                Err(e)
            }
        }
    }
}

/// mlockall(MCL_CURRENT | MCL_FUTURE).
pub fn lock_memory() -> io::Result<()> {
    // SAFETY: mlockall takes flags only and touches no memory of ours.
    let r = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
    if r == 0 {
        Ok(())
    } else {
        Err(io::Error::last_os_error())
    }
}

/// SCHED_FIFO at `priority` for the calling thread.
pub fn set_fifo(priority: i32) -> io::Result<()> {
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: `param` is a valid sched_param that outlives the call; pid 0 is the caller.
    let r = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
    if r == 0 {
        Ok(())
    } else {
        Err(io::Error::last_os_error())
    }
}

/// User and system CPU time of this process so far, ns.
pub fn cpu_time_ns() -> (u64, u64) {
    // SAFETY: rusage is plain data, valid when zeroed, and getrusage fills it.
    let ru = unsafe {
        let mut ru: libc::rusage = std::mem::zeroed();
        libc::getrusage(libc::RUSAGE_SELF, &mut ru);
        ru
    };
    let ns = |t: libc::timeval| t.tv_sec as u64 * 1_000_000_000 + t.tv_usec as u64 * 1_000;
    (ns(ru.ru_utime), ns(ru.ru_stime))
}

/// Number of CPUs this process may run on.
pub fn cpus() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Restores SIGPIPE's default disposition, which the Rust runtime sets to "ignore" before
/// `main`: a write to a pipe whose reader has gone (`armloop model … | head -1`) then ends the
/// process quietly, as it ends `cat` or `head`, where `println!` would panic on the EPIPE. Call
/// it first thing in `main`, before any thread starts. The loops' datagram sockets are not
/// concerned: a datagram whose peer has gone is refused with ECONNREFUSED, not a SIGPIPE.
pub fn default_sigpipe() {
    // SAFETY: signal(2) with SIG_DFL installs no handler of ours (no code of ours runs in
    // signal context) and touches no memory of ours; SIGPIPE is a valid signal number.
    unsafe { libc::signal(libc::SIGPIPE, libc::SIG_DFL) };
}

/// A flag that SIGINT or SIGTERM sets, registered once per process (signal-hook's
/// async-signal-safe handler); loops poll it at a tick boundary, stop there, and write their
/// logs and reports.
pub fn stop_flag() -> &'static std::sync::atomic::AtomicBool {
    use std::sync::{atomic::AtomicBool, Arc, OnceLock};
    static FLAG: OnceLock<Arc<AtomicBool>> = OnceLock::new();
    FLAG.get_or_init(|| {
        let flag = Arc::new(AtomicBool::new(false));
        for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            // Registration fails only for forbidden signals, which these are not.
            let _ = signal_hook::flag::register(sig, Arc::clone(&flag));
        }
        flag
    })
}

/// True once SIGINT or SIGTERM arrived (after [`stop_flag`] registered the handlers).
#[inline]
pub fn stop_requested() -> bool {
    stop_flag().load(std::sync::atomic::Ordering::Relaxed)
}

/// Sends SIGTERM to process `pid` (a child of ours).
pub fn terminate(pid: u32) {
    // Never 0 (the caller's process group) nor negative (a group): one child only.
    if let Ok(pid @ 1..) = libc::pid_t::try_from(pid) {
        // SAFETY: kill takes a pid and a signal number and touches no memory of ours.
        unsafe { libc::kill(pid, libc::SIGTERM) };
    }
}

/// This process's peak resident set since its `exec`, KiB (`VmHWM` in `/proc/self/status`).
pub fn peak_rss_kib() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}
