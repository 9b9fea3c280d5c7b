//! A sweep folder on disk: its `sweep.json` (the manifest), its records
//! files (`runs.jsonl`, `runs-K-of-N.jsonl`) read back with a cut last
//! line left out, the check that a folder holds this sweep (or nothing)
//! before anything is written, and its opening for a shard's records:
//! files made whole or not at all, the records file locked (`flock`) and,
//! under the lock, repaired.

use super::grid::Grid;
use super::options::SweepOptions;
use super::run::{Record, RunKey};
use super::shard::{LAYOUT, Layout};
use anyhow::{Context, Result, bail, ensure};
use fleet_core::params::Params;
use serde::{Deserialize, Serialize};
use std::collections::BTreeSet;
use std::io::BufRead;
use std::path::{Path, PathBuf};

/// What a sweep folder's `sweep.json` holds.
#[derive(Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub fleet_version: String,
    pub grid: Grid,
    pub params: Params,
}

pub const MANIFEST: &str = "sweep.json";

impl Manifest {
    pub fn read(dir: &Path) -> Result<Manifest> {
        let path = dir.join(MANIFEST);
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("{} is not a sweep folder: cannot read {}", dir.display(), path.display()))?;
        let manifest: Manifest =
            serde_json::from_str(&text).with_context(|| format!("{} is corrupt", path.display()))?;
        manifest.grid.check(&path.display().to_string())?;
        Ok(manifest)
    }
}

/// Every record in a sweep folder, from all its records files, in file
/// name order then line order. A last line cut short (an interrupted
/// sweep) is skipped; any other unreadable line is an error.
pub fn read_records(dir: &Path) -> Result<Vec<Record>> {
    Ok(read_records_files(dir)?.into_iter().flat_map(|(_, records, _)| records).collect())
}

/// Each records file of a folder (in name order) with its records and the
/// length of its intact part.
fn read_records_files(dir: &Path) -> Result<Vec<(PathBuf, Vec<Record>, u64)>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("cannot read sweep folder {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name().and_then(|n| n.to_str()).is_some_and(|n| n.starts_with("runs") && n.ends_with(".jsonl"))
        })
        .collect();
    files.sort();
    files
        .into_iter()
        .map(|path| {
            let (records, intact) = read_records_file(&path)?;
            Ok((path, records, intact))
        })
        .collect()
}

/// The records of one file and the length of its intact part.
fn read_records_file(path: &Path) -> Result<(Vec<Record>, u64)> {
    let file = std::fs::File::open(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut reader = std::io::BufReader::new(file);
    let (mut out, mut intact, mut line, mut number) = (Vec::new(), 0u64, String::new(), 0);
    loop {
        line.clear();
        let n = reader.read_line(&mut line).with_context(|| format!("cannot read {}", path.display()))?;
        if n == 0 {
            break;
        }
        number += 1;
        if !line.ends_with('\n') {
            // The last record was being written when the sweep stopped.
            break;
        }
        let record: Record = serde_json::from_str(&line)
            .with_context(|| format!("{} line {number} is not a run record", path.display()))?;
        out.push(record);
        intact += n as u64;
    }
    Ok((out, intact))
}

/// What a sweep folder already holds.
pub(super) struct Found {
    /// The replicates of its `sweep.json`, where the grid given is that
    /// grid with more of them.
    pub(super) grown_from: Option<u32>,
}

/// What sweep folder `dir` holds (nothing if it does not exist yet), once
/// it is known to hold a sweep of `manifest`'s grid and parameter set, or
/// nothing: its `sweep.json` is that sweep's, or the same with fewer
/// replicates (a sweep grown), and every record in it is a run of `runs`.
/// Reads only.
pub(super) fn check_folder(dir: &Path, manifest: &Manifest, runs: &[RunKey]) -> Result<Found> {
    let mut grown_from = None;
    if !dir.exists() {
        return Ok(Found { grown_from });
    }
    let given = &manifest.grid.name;
    let files = read_records_files(dir)?;
    if dir.join(MANIFEST).exists() {
        let found = Manifest::read(dir)?;
        let (had, wants) = (found.grid.replicates, manifest.grid.replicates);
        let but_replicates = Grid { replicates: wants, ..found.grid.clone() } == manifest.grid;
        if but_replicates && wants < had {
            bail!(
                "{} holds a sweep of grid '{given}' with {had} replicates, and {wants} given would leave out its replicates {} to {had} (a sweep folder can grow, not shrink); give --replicates {had} or more, or another --out",
                dir.display(),
                wants + 1
            );
        }
        if but_replicates && wants > had {
            grown_from = Some(had);
        } else if found.grid != manifest.grid {
            let same_name = if found.grid.name == *given { " (another grid of that name)" } else { "" };
            bail!(
                "{} holds a sweep of another grid: grid '{}' in its {MANIFEST}, grid '{given}' given{same_name}; give another --out, or the same grid and parameters to resume it",
                dir.display(),
                found.grid.name
            );
        }
        ensure!(
            found.params == manifest.params,
            "{} holds a sweep of grid '{given}' with another parameter set; give another --out, or the same parameters to resume it",
            dir.display()
        );
    } else if let Some((path, _, _)) = files.first() {
        bail!(
            "{} holds records ({}) but no {MANIFEST}: they are of no known grid, and grid '{given}' is not run over them; give another --out",
            dir.display(),
            path.display()
        );
    }
    let keys: BTreeSet<String> = runs.iter().map(RunKey::id).collect();
    for (path, records, _) in &files {
        if let Some((line, r)) = records.iter().enumerate().find(|(_, r)| !keys.contains(&r.key.id())) {
            bail!(
                "{} holds a record of another grid: {} line {} is not a run of grid '{given}' (the grid given, and the one in its {MANIFEST}): {}; give another --out",
                dir.display(),
                path.display(),
                line + 1,
                r.key.id()
            );
        }
    }
    Ok(Found { grown_from })
}

/// Make the checked folder ready for this sweep's records: its `sweep.json`
/// written (new, or grown to more replicates) and, for a shard, its
/// `shards.json`; this shard's records file opened and locked (a second
/// writer of the same shard, such as an array submitted twice, waits here
/// for the first to end), and then, under the lock, cut back to its intact
/// part. Returns that file and the keys of every run recorded in any
/// records file of the folder, read under the lock.
pub(super) fn open_folder(
    opts: &SweepOptions,
    manifest: &Manifest,
    found: Found,
) -> Result<(PathBuf, std::fs::File, BTreeSet<String>)> {
    std::fs::create_dir_all(&opts.out).with_context(|| format!("cannot create sweep folder {}", opts.out.display()))?;
    let manifest_path = opts.out.join(MANIFEST);
    let text = serde_json::to_string_pretty(manifest)? + "\n";
    if found.grown_from.is_some() {
        replace_file(&manifest_path, &text)?;
    } else if let Some(theirs) = create_file(&manifest_path, &text)?
        && theirs != text
    {
        // Written by another sweep since the folder was checked.
        let found = Manifest::read(&opts.out)?;
        bail!(
            "{} was started at the same moment by a sweep of another grid or parameter set (grid '{}' in its {MANIFEST}, grid '{}' given); give another --out",
            opts.out.display(),
            found.grid.name,
            manifest.grid.name
        );
    }
    if opts.shard.n > 1 {
        let ours = Layout { shards: opts.shard.n, slurm_first: opts.slurm_first };
        let path = opts.out.join(LAYOUT);
        if let Some(theirs) = create_file(&path, &(serde_json::to_string(&ours)? + "\n"))? {
            let theirs: Layout =
                serde_json::from_str(&theirs).with_context(|| format!("{} is corrupt", path.display()))?;
            let first_differs = matches!((theirs.slurm_first, ours.slurm_first), (Some(a), Some(b)) if a != b);
            ensure!(
                theirs.shards == ours.shards && !first_differs,
                "{}: another array started this folder at the same moment, split into {} shards{}; this task's is {} shards{}: submit one array per folder",
                path.display(),
                theirs.shards,
                theirs.slurm_first.map(|f| format!(" from Slurm task {f}")).unwrap_or_default(),
                ours.shards,
                ours.slurm_first.map(|f| format!(" from Slurm task {f}")).unwrap_or_default(),
            );
        }
    }
    let records_path = opts.out.join(opts.shard.file_name());
    let file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .read(true)
        .open(&records_path)
        .with_context(|| format!("cannot write {}", records_path.display()))?;
    lock(&file, &records_path)?;
    // Under the lock: what is recorded now, and this file's cut last line removed.
    let mut done = BTreeSet::new();
    for (path, records, intact) in read_records_files(&opts.out)? {
        if path == records_path && file.metadata()?.len() > intact {
            file.set_len(intact).with_context(|| format!("cannot repair {}", path.display()))?;
        }
        done.extend(records.iter().map(|r| r.key.id()));
    }
    Ok((records_path, file, done))
}

/// Take `file`'s exclusive lock (`flock`, which Linux also keeps on NFS),
/// waiting for a sweep that holds it, and saying so.
fn lock(file: &std::fs::File, path: &Path) -> Result<()> {
    use std::os::fd::AsRawFd as _;
    let fd = file.as_raw_fd();
    // SAFETY: flock on a descriptor this function borrows.
    if unsafe { libc::flock(fd, libc::LOCK_EX | libc::LOCK_NB) } == 0 {
        return Ok(());
    }
    let e = std::io::Error::last_os_error();
    if e.raw_os_error() != Some(libc::EWOULDBLOCK) {
        return Err(e).with_context(|| format!("cannot lock {}", path.display()));
    }
    fleet_core::say!(
        "fleet: another sweep writes {} (the same shard started twice?); waiting for it to end, then running what it left",
        path.display()
    );
    loop {
        // SAFETY: as above.
        if unsafe { libc::flock(fd, libc::LOCK_EX) } == 0 {
            return Ok(());
        }
        let e = std::io::Error::last_os_error();
        if e.kind() != std::io::ErrorKind::Interrupted {
            return Err(e).with_context(|| format!("cannot lock {}", path.display()));
        }
    }
}

/// A scratch name beside `path` that no other process or thread uses:
/// `NAME.PID-N.part`.
fn scratch_name(path: &Path) -> PathBuf {
    static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(format!(".{}-{n}.part", std::process::id()));
    path.with_file_name(name)
}

/// Create `path` holding `text`, whole or not at all (a scratch file
/// linked into place). If another process made it first: `Some(its text)`.
fn create_file(path: &Path, text: &str) -> Result<Option<String>> {
    let scratch = scratch_name(path);
    std::fs::write(&scratch, text).with_context(|| format!("cannot write {}", scratch.display()))?;
    let linked = std::fs::hard_link(&scratch, path);
    let _ = std::fs::remove_file(&scratch);
    match linked {
        Ok(()) => Ok(None),
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
            Ok(Some(std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?))
        }
        Err(e) => Err(e).with_context(|| format!("cannot write {}", path.display())),
    }
}

/// Replace `path` by `text` whole or not at all (a sweep grown rewrites
/// its `sweep.json`): a scratch file renamed over it.
fn replace_file(path: &Path, text: &str) -> Result<()> {
    let scratch = scratch_name(path);
    std::fs::write(&scratch, text)
        .and_then(|_| std::fs::rename(&scratch, path))
        .inspect_err(|_| {
            let _ = std::fs::remove_file(&scratch);
        })
        .with_context(|| format!("cannot write {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sweep::Shard;
    use crate::sweep::sweep;
    use crate::sweep::tests::{GRID, moved, options};

    /// Every file of `dir` with its bytes, by name.
    fn contents(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
        let mut out: Vec<_> =
            std::fs::read_dir(dir).unwrap().flatten().map(|e| (e.path(), std::fs::read(e.path()).unwrap())).collect();
        out.sort();
        out
    }

    /// The check and opening `sweep` does before its first run.
    fn open(opts: &SweepOptions) -> Result<(PathBuf, std::fs::File, BTreeSet<String>)> {
        let all = opts.grid.expand(&opts.params)?;
        let manifest = Manifest { fleet_version: "t".into(), grid: opts.grid.clone(), params: opts.params.clone() };
        let found = check_folder(&opts.out, &manifest, &all)?;
        open_folder(opts, &manifest, found)
    }

    /// A record line of each run of `grid` (results made up: only keys count here).
    fn lines(grid: &Grid) -> Vec<String> {
        let runs = grid.expand(&Params::builtin()).unwrap();
        let record = |key: RunKey| Record {
            key,
            steps: 1,
            completed: true,
            timed_out: false,
            all_failed_at: None,
            digest: "00".into(),
        };
        runs.into_iter().map(|k| serde_json::to_string(&record(k)).unwrap() + "\n").collect()
    }

    #[test]
    fn a_second_writer_of_a_shard_waits_and_never_cuts_the_first_ones_records() {
        let dir = std::env::temp_dir().join(format!("fleet-sweep-two-writers-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let grid = Grid::parse(&GRID.replace("runs = 1", "runs = 8"), "g.toml").unwrap();
        let lines = lines(&grid);
        let opts = options(&grid, &dir);
        let (path, mut first, done) = open(&opts).unwrap();
        assert!(done.is_empty());
        use std::io::Write as _;
        first.write_all(lines[0].as_bytes()).unwrap();
        let (tx, rx) = std::sync::mpsc::channel();
        let second = {
            let opts = opts.clone();
            std::thread::spawn(move || {
                let opened = open(&opts).map(|(_, _, done)| done);
                tx.send(()).unwrap();
                opened
            })
        };
        // The second waits for the first, which goes on appending meanwhile,
        // and ends in the middle of a line (as a killed sweep does).
        assert!(rx.recv_timeout(std::time::Duration::from_millis(300)).is_err(), "the second writer did not wait");
        for l in &lines[1..5] {
            first.write_all(l.as_bytes()).unwrap();
        }
        first.write_all(&lines[5].as_bytes()[..20]).unwrap();
        drop(first);
        let done = second.join().unwrap().unwrap();
        assert_eq!(done.len(), 5, "the second sees every whole record of the first");
        assert_eq!(std::fs::read_to_string(&path).unwrap(), lines[..5].concat(), "only the cut line is removed");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn sixteen_shards_starting_at_once_make_one_folder() {
        let root = std::env::temp_dir().join(format!("fleet-sweep-sixteen-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let grid = Grid::parse(&GRID.replace("runs = 1", "runs = 32"), "g.toml").unwrap();
        let (mut failures, mut tries) = (Vec::new(), 0);
        for t in 0..100 {
            let dir = root.join(t.to_string());
            let barrier = std::sync::Arc::new(std::sync::Barrier::new(16));
            let handles: Vec<_> = (1..=16)
                .map(|k| {
                    let opts = SweepOptions { shard: Shard { k, n: 16 }, slurm_first: Some(0), ..options(&grid, &dir) };
                    let barrier = barrier.clone();
                    std::thread::spawn(move || {
                        barrier.wait();
                        open(&opts).map(|(path, _, _)| path)
                    })
                })
                .collect();
            for h in handles {
                tries += 1;
                if let Err(e) = h.join().unwrap() {
                    failures.push(format!("{e:#}"));
                }
            }
            let names: Vec<String> =
                std::fs::read_dir(&dir).unwrap().flatten().map(|e| e.file_name().to_string_lossy().into()).collect();
            assert_eq!(names.len(), 18, "sweep.json, shards.json and 16 records files, no scratch file: {names:?}");
            assert_eq!(Layout::read(&dir).unwrap(), Some(Layout { shards: 16, slurm_first: Some(0) }));
            Manifest::read(&dir).unwrap();
        }
        assert_eq!((tries, failures.len()), (1600, 0), "{failures:?}");
        std::fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn a_folder_of_another_grid_is_refused_and_left_as_it_was() {
        let root = std::env::temp_dir().join(format!("fleet-sweep-conflict-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let a = Grid::parse(&GRID.replace("[\"none\"]", "[\"none\", \"goal\"]"), "a.toml").unwrap();
        let b = Grid::parse(&GRID.replace("\"plain\"", "\"other\""), "b.toml").unwrap();
        let (of_a, no_manifest, foreign) = (root.join("a"), root.join("no-manifest"), root.join("foreign"));
        assert_eq!(sweep(&options(&a, &of_a)).unwrap().ran, 2);
        // The same grid again: nothing to run, nothing refused.
        assert_eq!(sweep(&options(&a, &of_a)).unwrap().skipped, 2);
        let refused = |grid: &Grid, dir: &Path| {
            let before = contents(dir);
            let e = format!("{:#}", sweep(&options(grid, dir)).unwrap_err());
            assert_eq!(contents(dir), before, "a refused sweep touched {}", dir.display());
            e
        };
        let e = refused(&b, &of_a);
        assert!(e.contains(&format!("{} holds a sweep of another grid", of_a.display())), "{e}");
        assert!(e.contains("grid 'plain' in its sweep.json, grid 'other' given"), "{e}");
        let mut changed = a.clone();
        changed.studies[0].robots = vec![2];
        assert!(refused(&changed, &of_a).contains("(another grid of that name)"));
        // Records without a sweep.json.
        std::fs::create_dir_all(&no_manifest).unwrap();
        std::fs::copy(of_a.join("runs.jsonl"), no_manifest.join("runs.jsonl")).unwrap();
        let e = refused(&b, &no_manifest);
        assert!(e.contains("holds records") && e.contains("but no sweep.json") && e.contains("'other'"), "{e}");
        // Grid b's folder with a record of grid a in a shard's file.
        sweep(&options(&b, &foreign)).unwrap();
        std::fs::copy(of_a.join("runs.jsonl"), foreign.join("runs-2-of-2.jsonl")).unwrap();
        let e = refused(&b, &foreign);
        assert!(e.contains("holds a record of another grid") && e.contains("runs-2-of-2.jsonl line "), "{e}");
        assert!(e.contains("is not a run of grid 'other'") && e.contains(r#""comm":"goal""#), "{e}");
        std::fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn a_sweep_grown_to_more_replicates_keeps_every_record() {
        let dir = std::env::temp_dir().join(format!("fleet-sweep-grow-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let one = Grid::parse(&GRID.replace("[\"none\"]", "[\"none\", \"goal\"]"), "g.toml").unwrap();
        assert_eq!(sweep(&options(&one, &dir)).unwrap().ran, 2);
        let before = std::fs::read_to_string(dir.join("runs.jsonl")).unwrap();
        let three = Grid { replicates: 3, ..one.clone() };
        let s = sweep(&options(&three, &dir)).unwrap();
        assert_eq!((s.skipped, s.ran, s.grown_from, s.replicates), (2, 4, Some(1), 3));
        assert!(s.text().contains("(grown from 1 to 3 replicates)"), "{}", s.text());
        let after = std::fs::read_to_string(dir.join("runs.jsonl")).unwrap();
        assert!(after.starts_with(&before) && after.lines().count() == 6, "{after}");
        assert_eq!(Manifest::read(&dir).unwrap().grid, three, "sweep.json holds the grown grid");
        // Fewer replicates, or another grid as well, are refused untouched.
        let files = contents(&dir);
        let e = format!("{:#}", sweep(&options(&Grid { replicates: 2, ..one.clone() }, &dir)).unwrap_err());
        assert!(e.contains("with 3 replicates, and 2 given would leave out its replicates 3 to 3"), "{e}");
        assert!(e.contains("give --replicates 3 or more"), "{e}");
        let mut other = Grid { replicates: 4, ..one.clone() };
        other.studies[0].robots = vec![2];
        let e = format!("{:#}", sweep(&options(&other, &dir)).unwrap_err());
        assert!(e.contains("holds a sweep of another grid"), "{e}");
        let e = format!("{:#}", sweep(&SweepOptions { params: moved("0.05"), ..options(&three, &dir) }).unwrap_err());
        assert!(e.contains("another parameter set"), "{e}");
        let e = format!(
            "{:#}",
            sweep(&SweepOptions { params: moved("0.05"), ..options(&Grid { replicates: 4, ..one }, &dir) })
                .unwrap_err()
        );
        assert!(e.contains("another parameter set"), "{e}");
        assert_eq!(contents(&dir), files);
        // The same grid again has nothing to do.
        assert_eq!(sweep(&options(&three, &dir)).unwrap().skipped, 6);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_sweep_folder_with_a_bad_name_in_its_manifest_is_refused() {
        let dir = std::env::temp_dir().join(format!("fleet-sweep-manifest-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut grid = Grid::parse(GRID, "g.toml").unwrap();
        grid.studies[0].name = "../../figures".into();
        let manifest = Manifest { fleet_version: "test".into(), grid, params: Params::builtin() };
        std::fs::write(dir.join(MANIFEST), serde_json::to_string(&manifest).unwrap()).unwrap();
        let e = format!("{:#}", Manifest::read(&dir).unwrap_err());
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(e.contains("sweep.json") && e.contains("study name '../../figures' leaves"), "{e}");
    }
}
