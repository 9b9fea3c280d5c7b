//! The life of a fleet process: how the launcher starts one bound to
//! itself ([`supervised`]), how a process names itself, where it may run,
//! and how it ends ([`exit_with`]), shared by the roles of `fleet`.

use serde::Serialize;
use std::io::Write;
use std::os::fd::RawFd;
use std::os::unix::process::CommandExt;
use std::process::ExitCode;

/// How the launcher binds a child process to itself ([`supervised`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Binding {
    /// In the launcher's session: the arena and the monitor, trusted.
    Shared,
    /// Leader of a session of its own (`setsid`): an agent, which may be
    /// any program. Its session and process group are its pid, which every
    /// descendant keeps unless it leaves them itself ([`kill_session`]),
    /// and which a process cannot take on afterwards: what tells the
    /// arena whose agent a sample comes from ([`lineage`]).
    OwnSession,
}

/// Start `cmd` as a process of the launcher's fleet: it inherits the
/// fleet's claim (`claim_fd`, [`crate::isolation::Claim::fd`]), so the
/// fleet counts as running while it lives, and the kernel sends it
/// `on_launcher_death` the moment the launcher dies (Linux
/// `PR_SET_PDEATHSIG`), so that no process of a killed launcher lives on.
/// A launcher that is already gone when the child starts makes it exit at
/// once. (The signal follows the thread that started the child: start
/// them from the thread that supervises them.) The signal does not pass to
/// the child's own children: an agent's ([`Binding::OwnSession`]) are
/// ended with it by [`kill_session`].
pub fn supervised(cmd: &mut std::process::Command, claim_fd: RawFd, on_launcher_death: libc::c_int, binding: Binding) {
    let launcher = std::process::id() as libc::pid_t;
    let own_session = binding == Binding::OwnSession;
    // SAFETY: between fork and exec the closure makes only async-signal-safe
    // system calls (setsid, prctl, getppid, fcntl, _exit) and allocates nothing.
    unsafe {
        cmd.pre_exec(move || {
            if own_session && libc::setsid() < 0 {
                return Err(std::io::Error::last_os_error());
            }
            if libc::prctl(libc::PR_SET_PDEATHSIG, on_launcher_death as libc::c_ulong, 0, 0, 0) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            if libc::getppid() != launcher {
                libc::_exit(1);
            }
            // Keep the claim's descriptor across exec (it was opened close-on-exec).
            if libc::fcntl(claim_fd, libc::F_SETFD, 0) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
}

/// A process's parent and session, as the kernel has them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Lineage {
    pub parent: u32,
    pub session: u32,
}

/// Process `pid`'s parent and session (`/proc/PID/stat`), or `None` if it
/// does not run (or is a zombie). Read into a buffer on the stack: it
/// allocates nothing, so a port may ask it on its hot path.
pub fn lineage(pid: u32) -> Option<Lineage> {
    // "/proc/4294967295/stat\0"
    let mut path = [0u8; 32];
    let mut n = 0;
    for &b in b"/proc/" {
        path[n] = b;
        n += 1;
    }
    let mut digits = [0u8; 10];
    let (mut k, mut v) = (0, pid);
    loop {
        digits[k] = b'0' + (v % 10) as u8;
        k += 1;
        v /= 10;
        if v == 0 {
            break;
        }
    }
    for d in digits[..k].iter().rev() {
        path[n] = *d;
        n += 1;
    }
    for &b in b"/stat" {
        path[n] = b;
        n += 1;
    }
    let mut buf = [0u8; 512];
    // SAFETY: a NUL-terminated path; a read into a buffer of its own size.
    let len = unsafe {
        let fd = libc::open(path.as_ptr().cast(), libc::O_RDONLY | libc::O_CLOEXEC);
        if fd < 0 {
            return None;
        }
        let len = libc::read(fd, buf.as_mut_ptr().cast(), buf.len());
        libc::close(fd);
        len
    };
    parse_stat(buf.get(..usize::try_from(len).ok()?)?)
}

/// Parent and session from the text of `/proc/PID/stat`: `PID (COMM) S
/// PPID PGRP SID ...`, where COMM may hold anything, parentheses too (so
/// the fields start after the last `)`). A zombie (`Z`) or a dead process
/// (`X`) is none.
fn parse_stat(stat: &[u8]) -> Option<Lineage> {
    let close = stat.iter().rposition(|&b| b == b')')?;
    let mut fields = stat[close + 1..].split(|&b| b == b' ').filter(|f| !f.is_empty());
    let state = fields.next()?;
    if matches!(state, b"Z" | b"X") {
        return None;
    }
    let number = |f: &[u8]| -> Option<u32> {
        f.iter().try_fold(0u32, |acc, &b| {
            b.is_ascii_digit().then(|| acc.checked_mul(10)?.checked_add((b - b'0') as u32))?
        })
    };
    let parent = number(fields.next()?)?;
    let _group = fields.next()?;
    let session = number(fields.next()?)?;
    Some(Lineage { parent, session })
}

/// SIGKILL every process of session `session` (an agent started with
/// [`Binding::OwnSession`], whose pid it is): [`kill_sessions`] of one.
pub fn kill_session(session: u32) -> usize {
    kill_sessions(&[session])
}

/// SIGKILL every process of these sessions: each one's process group at
/// once, then any member that moved to a group of its own, found in
/// `/proc` (one look for all), again until none is left (a fork between
/// two looks is caught by the next). Returns how many processes outside
/// the groups it killed. Only a process that starts a session of its own
/// (`setsid`) leaves one: that one only a cgroup or a pid namespace
/// around the agent would hold.
pub fn kill_sessions(sessions: &[u32]) -> usize {
    let sessions: Vec<u32> = sessions.iter().copied().filter(|&s| s > 1 && s <= i32::MAX as u32).collect();
    for &group in &sessions {
        // SAFETY: a plain system call; a group that is gone is ESRCH, harmless.
        unsafe { libc::kill(-(group as libc::pid_t), libc::SIGKILL) };
    }
    let mut strays = 0;
    for _ in 0..8 {
        if sessions.is_empty() {
            break;
        }
        let members: Vec<u32> = std::fs::read_dir("/proc")
            .into_iter()
            .flatten()
            .flatten()
            .filter_map(|e| e.file_name().to_str()?.parse::<u32>().ok())
            .filter(|&pid| lineage(pid).is_some_and(|l| sessions.contains(&l.session)))
            .collect();
        if members.is_empty() {
            break;
        }
        for pid in members {
            strays += 1;
            // SAFETY: a plain system call.
            unsafe { libc::kill(pid as libc::pid_t, libc::SIGKILL) };
        }
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    strays
}

/// Whether the process that started this one is gone (this one has been
/// handed to another parent). `parent` is what `getppid` said at start.
pub fn orphaned(parent: u32) -> bool {
    // SAFETY: a plain system call.
    unsafe { libc::getppid() as u32 != parent }
}

/// This process's parent now.
pub fn parent() -> u32 {
    // SAFETY: a plain system call.
    unsafe { libc::getppid() as u32 }
}

/// Print the process's report, if it has one, as one JSON line on stdout
/// (the launcher reads the last line), or the error with its causes on
/// stderr, prefixed with `role`; exit 0 or 1.
pub fn exit_with<R: Serialize>(role: &str, result: anyhow::Result<Option<R>>) -> ExitCode {
    match result {
        Ok(report) => {
            if let Some(r) = report {
                // A launcher that died leaves no reader: say so, do not panic.
                let line = serde_json::to_string(&r).expect("a report serializes");
                if let Err(e) = writeln!(std::io::stdout().lock(), "{line}") {
                    crate::say!("{role}: cannot hand its report to the launcher ({e}); exits");
                    return ExitCode::FAILURE;
                }
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            crate::say!("error: {role}: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// Name the calling thread `name` for the kernel (Linux `PR_SET_NAME`, cut
/// to its 15 bytes): called on a process's main thread, this is the name
/// `top`, `ps -o comm`, `pgrep` and `perf` show, where every fleet process
/// started as `fleet ROLE` would otherwise be `fleet`.
pub fn set_name(name: &str) {
    let mut bytes = [0u8; 16];
    let n = name.len().min(15);
    bytes[..n].copy_from_slice(&name.as_bytes()[..n]);
    // SAFETY: `bytes` is NUL-terminated and outlives the call, which copies it.
    // A failure leaves the old name, which is harmless.
    unsafe { libc::prctl(libc::PR_SET_NAME, bytes.as_ptr() as libc::c_ulong, 0, 0, 0) };
}

/// The cores this machine gives the process (at least 1).
pub fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// The CPUs this process may run on, in order (Linux `sched_getaffinity`).
pub fn allowed_cpus() -> std::io::Result<Vec<usize>> {
    // SAFETY: a zeroed cpu_set_t is empty; the call fills it for this process.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    if unsafe { libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) } != 0 {
        return Err(std::io::Error::last_os_error());
    }
    // SAFETY: CPU_ISSET only reads the set.
    Ok((0..libc::CPU_SETSIZE as usize).filter(|&c| unsafe { libc::CPU_ISSET(c, &set) }).collect())
}

/// Where `--pin` puts the `k`-th process of a fleet (0: the arena, 1 + i:
/// robot i's agent): the `k`-th of `cpus`, modulo their number.
pub fn placement(cpus: &[usize], k: usize) -> std::io::Result<usize> {
    match cpus.len() {
        0 => Err(std::io::Error::other("no CPU is allowed")),
        n => Ok(cpus[k % n]),
    }
}

/// Let process `pid` (0: the calling thread) run only on `cpus` (Linux
/// `sched_setaffinity`).
pub fn pin(pid: u32, cpus: &[usize]) -> std::io::Result<()> {
    // SAFETY: a zeroed cpu_set_t is empty; CPU_SET adds CPUs below CPU_SETSIZE.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    for &cpu in cpus {
        if cpu >= libc::CPU_SETSIZE as usize {
            return Err(std::io::Error::new(std::io::ErrorKind::InvalidInput, format!("no CPU {cpu}")));
        }
        unsafe { libc::CPU_SET(cpu, &mut set) };
    }
    if unsafe { libc::sched_setaffinity(pid as libc::pid_t, std::mem::size_of::<libc::cpu_set_t>(), &set) } != 0 {
        return Err(std::io::Error::last_os_error());
    }
    Ok(())
}

/// A new folder only this user may use (`mkdtemp`: mode 0700, never an
/// existing folder or a link), named `TEMPLATE` plus six random characters;
/// `template` names it whole in the error.
pub fn private_dir(template: &std::path::Path) -> std::io::Result<std::path::PathBuf> {
    use std::os::unix::ffi::OsStrExt;
    let mut bytes = template.as_os_str().as_bytes().to_vec();
    bytes.extend_from_slice(b"XXXXXX\0");
    // SAFETY: a NUL-terminated template that mkdtemp fills in place.
    let made = unsafe { libc::mkdtemp(bytes.as_mut_ptr().cast()) };
    if made.is_null() {
        return Err(std::io::Error::last_os_error());
    }
    bytes.pop();
    Ok(std::path::PathBuf::from(std::ffi::OsStr::from_bytes(&bytes)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stat_line_gives_parent_and_session_whatever_the_command_name() {
        let l = parse_stat(b"4242 (a) b) (c) S 17 4242 4240 34816 4242 4194560 0").unwrap();
        assert_eq!(l, Lineage { parent: 17, session: 4240 });
        assert_eq!(parse_stat(b"4242 (z) Z 17 4242 4240 0"), None, "a zombie runs no more");
        assert_eq!(parse_stat(b"4242 (short) S 17"), None);
        let me = lineage(std::process::id()).unwrap();
        assert_eq!(me.parent, parent());
        // SAFETY: plain system calls.
        assert_eq!(me.session as libc::pid_t, unsafe { libc::getsid(0) });
        assert_eq!(lineage(u32::MAX), None);
    }

    #[test]
    fn a_session_is_killed_with_every_process_in_it() {
        // A session leader whose child moves to a group of its own.
        let mut cmd = std::process::Command::new("sh");
        cmd.args(["-c", "sh -c 'set -m; sleep 300 & wait' & sleep 300"]);
        // SAFETY: setsid is async-signal-safe.
        unsafe {
            cmd.pre_exec(|| if libc::setsid() < 0 { Err(std::io::Error::last_os_error()) } else { Ok(()) });
        }
        let mut leader = cmd.spawn().unwrap();
        let session = leader.id();
        let members = || {
            std::fs::read_dir("/proc")
                .unwrap()
                .flatten()
                .filter_map(|e| e.file_name().to_str()?.parse::<u32>().ok())
                .filter(|&p| lineage(p).is_some_and(|l| l.session == session))
                .count()
        };
        let start = std::time::Instant::now();
        while members() < 4 && start.elapsed() < std::time::Duration::from_secs(5) {
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
        assert!(members() >= 4, "the session has its processes");
        kill_session(session);
        leader.wait().unwrap();
        let start = std::time::Instant::now();
        while members() > 0 && start.elapsed() < std::time::Duration::from_secs(5) {
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
        assert_eq!(members(), 0, "nothing of the session is left");
    }

    #[test]
    fn a_process_can_be_pinned_to_a_cpu_it_may_use() {
        let cpus = super::allowed_cpus().unwrap();
        assert!(!cpus.is_empty());
        let mut child = std::process::Command::new("sleep").arg("5").spawn().unwrap();
        super::pin(child.id(), &cpus[cpus.len() - 1..]).unwrap();
        let status = std::fs::read_to_string(format!("/proc/{}/status", child.id())).unwrap();
        let allowed = status.lines().find(|l| l.starts_with("Cpus_allowed_list:")).unwrap();
        assert_eq!(allowed.split_whitespace().last().unwrap(), cpus[cpus.len() - 1].to_string());
        assert!(super::pin(child.id(), &[usize::MAX]).is_err());
        child.kill().unwrap();
        child.wait().unwrap();
    }
}
