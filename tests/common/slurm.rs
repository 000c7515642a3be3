//! A real single-node Slurm cluster for the sweep executor's tests: Debian's `munged`,
//! `slurmctld` and `slurmd`, started in the foreground from a temporary folder with a
//! `slurm.conf` of their own on 127.0.0.1 (free ports), and stopped by pid when the
//! [`Cluster`] is dropped. Without Slurm (or not as root, which `slurmd` needs to start jobs)
//! the tests skip, unless `DESCRY_REQUIRE_SLURM=1` (CI, after `scripts/setup.sh --slurm`)
//! makes them fail.

use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The daemons of a running cluster, and the config its clients need (`SLURM_CONF`).
pub struct Cluster {
    /// The folder holding the config, state, spool, logs and the munge socket.
    pub dir: tempfile::TempDir,
    daemons: Vec<Child>,
}

/// The daemons and clients the cluster needs.
const PROGRAMS: [&str; 6] = ["munged", "slurmctld", "slurmd", "sbatch", "squeue", "sinfo"];

fn program(name: &str) -> PathBuf {
    let path = std::env::var_os("PATH").unwrap_or_default();
    std::env::split_paths(&path)
        .map(|d| d.join(name))
        .chain([Path::new("/usr/sbin").join(name)])
        .find(|p| p.is_file())
        .unwrap_or_default()
}

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0").and_then(|l| l.local_addr()).map(|a| a.port()).expect("a free port")
}

fn is_root() -> bool {
    Command::new("id").arg("-u").output().map(|o| String::from_utf8_lossy(&o.stdout).trim() == "0").unwrap_or(false)
}

/// The cluster's `slurm.conf`: one node (this machine as `localhost`), one partition, no
/// accounting, no cgroups.
fn config(dir: &Path, ctld_port: u16, d_port: u16) -> String {
    let cpus = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    let d = dir.display();
    format!(
        "ClusterName=descrytest\nSlurmctldHost=localhost(127.0.0.1)\nSlurmctldPort={ctld_port}\nSlurmdPort={d_port}\n\
         AuthType=auth/munge\nAuthInfo=socket={d}/munge.sock\nCredType=cred/munge\nSlurmUser=root\nSlurmdUser=root\n\
         StateSaveLocation={d}/state\nSlurmdSpoolDir={d}/spool\nSlurmctldPidFile={d}/slurmctld.pid\n\
         SlurmdPidFile={d}/slurmd.pid\nSlurmctldLogFile={d}/slurmctld.log\nSlurmdLogFile={d}/slurmd.log\n\
         ProctrackType=proctrack/linuxproc\nTaskPlugin=task/none\nJobAcctGatherType=jobacct_gather/none\n\
         AccountingStorageType=accounting_storage/none\nJobCompType=jobcomp/none\nSchedulerType=sched/builtin\n\
         SelectType=select/cons_tres\nSelectTypeParameters=CR_CPU\nMpiDefault=none\nReturnToService=2\n\
         NodeName=localhost NodeAddr=127.0.0.1 CPUs={cpus} State=UNKNOWN\n\
         PartitionName=debug Nodes=localhost Default=YES MaxTime=INFINITE State=UP\n"
    )
}

fn spawn(cmd: &mut Command, log: &Path) -> Child {
    let out = std::fs::File::create(log).expect("daemon log");
    let err = out.try_clone().expect("daemon log");
    cmd.stdin(Stdio::null()).stdout(out).stderr(err).spawn().unwrap_or_else(|e| panic!("cannot start {cmd:?}: {e}"))
}

impl Cluster {
    /// Starts the cluster and waits for its node to be idle; `None` (after saying why) where
    /// Slurm is missing or this is not root, and `DESCRY_REQUIRE_SLURM` is not `1`.
    pub fn start() -> Option<Cluster> {
        let missing: Vec<&str> = PROGRAMS.iter().copied().filter(|p| !program(p).is_file()).collect();
        let why = if !missing.is_empty() {
            Some(format!("Slurm is missing ({})", missing.join(", ")))
        } else if !is_root() {
            Some("slurmd needs root to start jobs".to_string())
        } else {
            None
        };
        if let Some(why) = why {
            assert!(
                std::env::var("DESCRY_REQUIRE_SLURM").as_deref() != Ok("1"),
                "DESCRY_REQUIRE_SLURM=1 but {why}: run scripts/setup.sh --slurm as root"
            );
            eprintln!("skipped: {why} (scripts/setup.sh --slurm installs it)");
            return None;
        }
        let dir = tempfile::Builder::new().prefix("slurm").tempdir_in("/tmp").expect("temp folder");
        let d = dir.path();
        for sub in ["state", "spool"] {
            std::fs::create_dir_all(d.join(sub)).unwrap();
        }
        let key = d.join("munge.key");
        let mut random = vec![0u8; 1024];
        std::io::Read::read_exact(&mut std::fs::File::open("/dev/urandom").unwrap(), &mut random).unwrap();
        std::fs::write(&key, random).unwrap();
        std::fs::set_permissions(&key, std::os::unix::fs::PermissionsExt::from_mode(0o600)).unwrap();
        let mut cluster = Cluster { daemons: Vec::new(), dir };
        let d = cluster.dir.path().to_path_buf();
        let sock = d.join("munge.sock");
        cluster.daemons.push(spawn(
            Command::new(program("munged"))
                .arg("-F")
                .arg("-f")
                .arg(format!("--socket={}", sock.display()))
                .arg(format!("--key-file={}", key.display()))
                .arg(format!("--log-file={}", d.join("munged.log").display()))
                .arg(format!("--pid-file={}", d.join("munged.pid").display()))
                .arg(format!("--seed-file={}", d.join("munged.seed").display())),
            &d.join("munged.out"),
        ));
        cluster.wait_for("the munge socket", || sock.exists());
        let conf = d.join("slurm.conf");
        std::fs::write(&conf, config(&d, free_port(), free_port())).unwrap();
        for (daemon, extra) in [("slurmctld", vec![]), ("slurmd", vec!["-N", "localhost"])] {
            let mut cmd = Command::new(program(daemon));
            cmd.arg("-D").arg("-f").arg(&conf).args(extra).env("SLURM_CONF", &conf);
            cluster.daemons.push(spawn(&mut cmd, &d.join(format!("{daemon}.out"))));
        }
        cluster.wait_for("the node to be idle", || {
            let out = Command::new(program("sinfo")).args(["-h", "-o", "%t"]).env("SLURM_CONF", &conf).output();
            out.map(|o| String::from_utf8_lossy(&o.stdout).trim() == "idle").unwrap_or(false)
        });
        Some(cluster)
    }

    /// The `slurm.conf` clients are pointed at with `SLURM_CONF`.
    pub fn conf(&self) -> PathBuf {
        self.dir.path().join("slurm.conf")
    }

    fn wait_for(&self, what: &str, ready: impl Fn() -> bool) {
        let start = Instant::now();
        while !ready() {
            if start.elapsed() > Duration::from_secs(60) {
                let logs: String = ["munged.out", "slurmctld.out", "slurmd.out", "slurmctld.log", "slurmd.log"]
                    .iter()
                    .map(|f| {
                        format!("--- {f}\n{}\n", std::fs::read_to_string(self.dir.path().join(f)).unwrap_or_default())
                    })
                    .collect();
                panic!("the test cluster did not come up: no {what} after 60 s\n{logs}");
            }
            std::thread::sleep(Duration::from_millis(200));
        }
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        // slurmd, then slurmctld, then munged: each stopped by its pid.
        for child in self.daemons.iter_mut().rev() {
            let _ = Command::new("kill").arg("-TERM").arg(child.id().to_string()).status();
            let start = Instant::now();
            while matches!(child.try_wait(), Ok(None)) && start.elapsed() < Duration::from_secs(10) {
                std::thread::sleep(Duration::from_millis(100));
            }
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}
