//! The life of a fleet process: how the launcher starts one bound to
//! itself ([`supervised`]), how a process names itself, where it may run,
//! and how it ends ([`exit_with`]), shared by the roles of `fleet`.

use serde::Serialize;
use std::io::Write;
use std::os::fd::RawFd;
use std::os::unix::process::CommandExt;
use std::process::ExitCode;

/// Start `cmd` as a process of the launcher's fleet: it inherits the
/// fleet's claim (`claim_fd`, [`crate::isolation::Claim::fd`]), so the
/// fleet counts as running while it lives, and the kernel sends it
/// `on_launcher_death` the moment the launcher dies (Linux
/// `PR_SET_PDEATHSIG`), so that no process of a killed launcher lives on.
/// A launcher that is already gone when the child starts makes it exit at
/// once. (The signal follows the thread that started the child: start
/// them from the thread that supervises them.)
pub fn supervised(cmd: &mut std::process::Command, claim_fd: RawFd, on_launcher_death: libc::c_int) {
    let launcher = std::process::id() as libc::pid_t;
    // SAFETY: between fork and exec the closure makes only async-signal-safe
    // system calls (prctl, getppid, fcntl, _exit) and allocates nothing.
    unsafe {
        cmd.pre_exec(move || {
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
                    eprintln!("{role}: cannot hand its report to the launcher ({e}); exits");
                    return ExitCode::FAILURE;
                }
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {role}: {e:#}");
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
