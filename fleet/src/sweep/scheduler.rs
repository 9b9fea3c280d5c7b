//! `--shard auto`: the share a batch scheduler's array job gives a task,
//! from its environment (Slurm, a Kubernetes Indexed Job) and the layout
//! of the folder it writes to.

use super::shard::{LAYOUT, Layout, Shard};
use std::str::FromStr;

/// `--shard`: a share given as `K/N`, or `auto`: the share a batch
/// scheduler's array job gives this task ([`Shard::from_scheduler`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShardArg {
    Given(Shard),
    Auto,
}

impl FromStr for ShardArg {
    type Err = String;
    fn from_str(s: &str) -> Result<ShardArg, String> {
        match s {
            "auto" => Ok(ShardArg::Auto),
            _ => s.parse().map(ShardArg::Given),
        }
    }
}

impl ShardArg {
    /// The share, with `auto` read from this process's environment and the
    /// layout of the folder it writes to (`layout`: its `shards.json`, if
    /// it has one; see [`Shard::from_array`]). Also the first task ID of a
    /// Slurm array, for the folder's layout. Reads only.
    pub fn resolve(self, layout: Option<&Layout>) -> Result<(Shard, Option<usize>), String> {
        let (shard, first) = match self {
            ShardArg::Given(s) => (s, None),
            ShardArg::Auto => Shard::from_array(&Array::from_env(|name| std::env::var(name).ok())?, layout)?,
        };
        shard.fits(layout)?;
        Ok((shard, first))
    }
}

/// The variable a Kubernetes Indexed Job is told its number of shards in
/// (Kubernetes gives each pod its index, `JOB_COMPLETION_INDEX`, but not the
/// job's `completions`; the job's manifest sets this to the same number).
pub const K8S_SHARDS_VAR: &str = "FLEET_SHARDS";

/// What a batch scheduler tells a task of an array job.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Array {
    /// Slurm: `SLURM_ARRAY_TASK_ID`, `_MIN` (0 if unset), `_MAX` (the
    /// last task given `_COUNT`, if unset), `_COUNT` and `_STEP` (1 if unset).
    Slurm { id: usize, min: usize, max: usize, count: usize, step: usize },
    /// A Kubernetes Indexed Job: `JOB_COMPLETION_INDEX` and [`K8S_SHARDS_VAR`].
    Kubernetes { index: usize, shards: usize },
}

impl Array {
    /// The array this task is part of, from the scheduler's variables
    /// (`env` looks one up).
    pub fn from_env(env: impl Fn(&str) -> Option<String>) -> Result<Array, String> {
        let number = |name: &str| -> Result<Option<usize>, String> {
            env(name).map(|v| v.trim().parse::<usize>().map_err(|_| format!("{name}={v} is not a number"))).transpose()
        };
        if let Some(id) = number("SLURM_ARRAY_TASK_ID")? {
            let count = number("SLURM_ARRAY_TASK_COUNT")?
                .ok_or("--shard auto: SLURM_ARRAY_TASK_ID is set but SLURM_ARRAY_TASK_COUNT is not")?;
            let min = number("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
            let step = number("SLURM_ARRAY_TASK_STEP")?.unwrap_or(1);
            let max = number("SLURM_ARRAY_TASK_MAX")?.unwrap_or((min + count.max(1) - 1) * step.max(1));
            return Ok(Array::Slurm { id, min, max, count, step });
        }
        if let Some(index) = number("JOB_COMPLETION_INDEX")? {
            let shards = number(K8S_SHARDS_VAR)?.ok_or(format!(
                "--shard auto: JOB_COMPLETION_INDEX is set but {K8S_SHARDS_VAR} (the job's completions) is not"
            ))?;
            return Ok(Array::Kubernetes { index, shards });
        }
        Err(format!(
            "--shard auto: no batch scheduler's array variables are set (Slurm: SLURM_ARRAY_TASK_ID and SLURM_ARRAY_TASK_COUNT; a Kubernetes Indexed Job: JOB_COMPLETION_INDEX and {K8S_SHARDS_VAR}); give --shard K/N"
        ))
    }
}

impl Shard {
    /// The share of a task of `array` in a folder of `layout` (none: a
    /// folder no shard has started), and the first task ID of a Slurm
    /// array that the folder's layout is to record:
    ///
    /// - Slurm, in a folder started by a Slurm array: task ID `I` is shard
    ///   `I - first + 1` of the folder's `N`, whatever job it runs in (a task
    ///   resubmitted alone, `sbatch --array=7`, is shard 8/16, not 1/1);
    ///   an ID outside that array is refused.
    /// - Slurm otherwise: K = ID - MIN + 1, N = COUNT, for an array without
    ///   a step or gaps only (`--array=A-B`: MAX - MIN + 1 = COUNT): others
    ///   are refused, with the command that works.
    /// - Kubernetes: K = INDEX + 1, N = FLEET_SHARDS (an index ≥ N is refused).
    pub fn from_array(array: &Array, layout: Option<&Layout>) -> Result<(Shard, Option<usize>), String> {
        let shard = |k: usize, n: usize, from: &str| -> Result<Shard, String> {
            if n == 0 || k == 0 || k > n {
                return Err(format!("--shard auto: {from} gives shard {k} of {n}, outside 1..={n}"));
            }
            Ok(Shard { k, n })
        };
        if let (Array::Slurm { id, .. }, Some(Layout { shards, slurm_first: Some(first) })) = (array, layout) {
            let (id, first, shards) = (*id, *first, *shards);
            let last = first + shards - 1;
            if !(first..=last).contains(&id) {
                return Err(format!(
                    "--shard auto: Slurm task {id} is outside the array {first}-{last} this folder's sweep was started with (its {LAYOUT}); resubmit tasks of that array (sbatch --array=K, or scontrol requeue JOBID_K), or give another --out"
                ));
            }
            let from = format!("Slurm task {id} of the folder's array {first}-{last}");
            return Ok((shard(id - first + 1, shards, &from)?, Some(first)));
        }
        match *array {
            Array::Slurm { id, min, max, count, step } => {
                let whole = "submit the whole array as --array=A-B (each task then resumes its shard), or resume one task with scontrol requeue JOBID_K";
                if step != 1 {
                    return Err(format!(
                        "--shard auto: a Slurm array with step {step} cannot be mapped onto shards; {whole}"
                    ));
                }
                if max < min || max - min + 1 != count {
                    return Err(format!(
                        "--shard auto: a Slurm array with gaps (tasks {min} to {max}, {count} of them) cannot be mapped onto shards; {whole}"
                    ));
                }
                let k = id
                    .checked_sub(min)
                    .ok_or(format!("--shard auto: SLURM_ARRAY_TASK_ID={id} is below SLURM_ARRAY_TASK_MIN={min}"))?
                    + 1;
                Ok((shard(k, count, &format!("Slurm (task {id}, first {min}, {count} tasks)"))?, Some(min)))
            }
            Array::Kubernetes { index, shards } => {
                Ok((shard(index + 1, shards, &format!("Kubernetes (index {index}, {K8S_SHARDS_VAR}={shards})"))?, None))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn slurm(id: usize, min: usize, max: usize, count: usize, step: usize) -> Array {
        Array::Slurm { id, min, max, count, step }
    }

    #[test]
    fn a_schedulers_array_gives_disjoint_shards_that_cover_the_grid() {
        let env = |vars: Vec<(&'static str, String)>| {
            move |name: &str| vars.iter().find(|(k, _)| *k == name).map(|(_, v)| v.clone())
        };
        // Slurm --array=1-4 and a Kubernetes Indexed Job of 4 completions.
        let slurm: Vec<Shard> = (1..=4)
            .map(|id| {
                let vars = vec![
                    ("SLURM_ARRAY_TASK_ID", id.to_string()),
                    ("SLURM_ARRAY_TASK_MIN", "1".into()),
                    ("SLURM_ARRAY_TASK_MAX", "4".into()),
                    ("SLURM_ARRAY_TASK_COUNT", "4".into()),
                ];
                Shard::from_array(&Array::from_env(env(vars)).unwrap(), None).unwrap().0
            })
            .collect();
        let k8s: Vec<Shard> = (0..4)
            .map(|i| {
                let vars = vec![("JOB_COMPLETION_INDEX", i.to_string()), (K8S_SHARDS_VAR, "4".into())];
                Shard::from_array(&Array::from_env(env(vars)).unwrap(), None).unwrap().0
            })
            .collect();
        assert_eq!(slurm, k8s);
        for run in 0..1000 {
            assert_eq!(slurm.iter().filter(|s| s.takes(run)).count(), 1, "run {run}");
        }
        let refused = |vars: Vec<(&'static str, String)>, needle: &str| {
            let e = Array::from_env(env(vars)).and_then(|a| Shard::from_array(&a, None)).unwrap_err();
            assert!(e.contains(needle), "{e}");
        };
        refused(vec![], "no batch scheduler");
        refused(vec![("SLURM_ARRAY_TASK_ID", "3".into())], "SLURM_ARRAY_TASK_COUNT");
        refused(vec![("SLURM_ARRAY_TASK_ID", "4".into()), ("SLURM_ARRAY_TASK_COUNT", "4".into())], "shard 5 of 4");
        refused(
            vec![
                ("SLURM_ARRAY_TASK_ID", "2".into()),
                ("SLURM_ARRAY_TASK_COUNT", "4".into()),
                ("SLURM_ARRAY_TASK_STEP", "2".into()),
            ],
            "step 2",
        );
        refused(vec![("JOB_COMPLETION_INDEX", "x".into())], "JOB_COMPLETION_INDEX=x");
        refused(vec![("JOB_COMPLETION_INDEX", "0".into())], K8S_SHARDS_VAR);
        // FLEET_SHARDS below the job's completions: the indexes past it are refused.
        refused(vec![("JOB_COMPLETION_INDEX", "8".into()), (K8S_SHARDS_VAR, "8".into())], "shard 9 of 8");
        assert_eq!("auto".parse::<ShardArg>(), Ok(ShardArg::Auto));
        assert_eq!("2/3".parse::<ShardArg>(), Ok(ShardArg::Given(Shard { k: 2, n: 3 })));
    }

    /// Every Slurm array tried on a real cluster: what each task gives in a
    /// fresh folder, and in a folder an array 0-15 started.
    #[test]
    fn slurm_shards_come_from_the_array_that_started_the_folder() {
        let fresh = |a: Array| Shard::from_array(&a, None);
        let of16 = Layout { shards: 16, slurm_first: Some(0) };
        let started = |a: Array| Shard::from_array(&a, Some(&of16));
        let s = |k, n| Shard { k, n };
        // Contiguous, from 0 and from elsewhere: K = ID - MIN + 1, the first ID recorded.
        assert_eq!(fresh(slurm(0, 0, 15, 16, 1)), Ok((s(1, 16), Some(0))));
        assert_eq!(fresh(slurm(15, 0, 15, 16, 1)), Ok((s(16, 16), Some(0))));
        assert_eq!(fresh(slurm(7, 6, 8, 3, 1)), Ok((s(2, 3), Some(6))));
        // A single index in a fresh folder is the whole; in a started one, its own shard.
        assert_eq!(fresh(slurm(7, 7, 7, 1, 1)), Ok((s(1, 1), Some(7))));
        assert_eq!(started(slurm(7, 7, 7, 1, 1)), Ok((s(8, 16), Some(0))));
        // A list (--array=3,7): refused in a fresh folder, each its shard in a started one.
        assert!(fresh(slurm(3, 3, 7, 2, 1)).unwrap_err().contains("with gaps (tasks 3 to 7, 2 of them)"));
        assert_eq!(started(slurm(3, 3, 7, 2, 1)), Ok((s(4, 16), Some(0))));
        assert_eq!(started(slurm(7, 3, 7, 2, 1)), Ok((s(8, 16), Some(0))));
        // Gaps (--array=0,1,3) and a step (--array=0-6:2) in a fresh folder: refused, saying what works.
        for a in [slurm(0, 0, 3, 3, 1), slurm(3, 0, 3, 3, 1), slurm(2, 0, 6, 4, 2)] {
            let e = fresh(a).unwrap_err();
            assert!(e.contains("--array=A-B") && e.contains("scontrol requeue"), "{e}");
        }
        // The whole array again: the same shards.
        for id in 0..16 {
            assert_eq!(started(slurm(id, 0, 15, 16, 1)).unwrap().0, s(id + 1, 16));
        }
        // A task outside the folder's array.
        let e = started(slurm(16, 16, 16, 1, 1)).unwrap_err();
        assert!(e.contains("Slurm task 16 is outside the array 0-15"), "{e}");
        // A folder of an array from 4: task 7 is shard 4.
        let from4 = Layout { shards: 4, slurm_first: Some(4) };
        assert_eq!(Shard::from_array(&slurm(7, 7, 7, 1, 1), Some(&from4)), Ok((s(4, 4), Some(4))));
        // A Kubernetes index in a folder of 16: its shard; FLEET_SHARDS otherwise is refused.
        let k8s = |index, shards| {
            let (shard, first) = Shard::from_array(&Array::Kubernetes { index, shards }, Some(&of16))?;
            shard.fits(Some(&of16)).map(|()| (shard, first))
        };
        assert_eq!(k8s(3, 16), Ok((s(4, 16), None)));
        assert!(k8s(3, 8).unwrap_err().contains("split into 16 shards"));
        // Given: another N is refused, the whole is not.
        assert!(ShardArg::Given(s(1, 4)).resolve(Some(&of16)).unwrap_err().contains("split into 16 shards"));
        assert_eq!(ShardArg::Given(s(1, 1)).resolve(Some(&of16)), Ok((s(1, 1), None)));
    }
}
