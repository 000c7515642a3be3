//! A local S3 server for the remote cache tier's tests: moto's server (from the Python
//! package registry, installed by `scripts/setup.sh --s3` into a virtual environment) on a
//! free port of 127.0.0.1, with IAM checks on, so that wrong credentials are refused as by
//! S3. The first requests create a user with S3 rights, its access key and a bucket; the
//! server is stopped by pid when the [`S3Server`] is dropped. Without moto the tests skip,
//! unless `DESCRY_REQUIRE_S3=1` (CI) makes them fail.

use std::net::TcpListener;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// A running moto server and the credentials it accepts.
pub struct S3Server {
    /// `http://127.0.0.1:PORT`.
    pub endpoint: String,
    /// The bucket created at start.
    pub bucket: String,
    /// An access key id and secret the server accepts.
    pub keys: (String, String),
    /// The virtual environment's Python, with boto3 (moto's dependency).
    pub python: PathBuf,
    child: Child,
    _dir: tempfile::TempDir,
}

/// Where `scripts/setup.sh --s3` puts moto's virtual environment.
fn venv() -> PathBuf {
    super::tools_dir().join("moto")
}

/// Creates a user with full S3 rights, its access key and `bucket`; prints the key.
const BOOTSTRAP: &str = r#"
import json, sys, boto3
endpoint, bucket = sys.argv[1], sys.argv[2]
kw = dict(endpoint_url=endpoint, region_name="us-east-1", aws_access_key_id="bootstrap", aws_secret_access_key="bootstrap")
iam = boto3.client("iam", **kw)
iam.create_user(UserName="descry")
iam.put_user_policy(UserName="descry", PolicyName="s3", PolicyDocument=json.dumps(
    {"Version": "2012-10-17", "Statement": [{"Effect": "Allow", "Action": "s3:*", "Resource": "*"}]}))
key = iam.create_access_key(UserName="descry")["AccessKey"]
s3 = boto3.client("s3", **dict(kw, aws_access_key_id=key["AccessKeyId"], aws_secret_access_key=key["SecretAccessKey"]))
s3.create_bucket(Bucket=bucket)
print(key["AccessKeyId"], key["SecretAccessKey"])
"#;

impl S3Server {
    /// Starts the server, or `None` (after saying why) where moto is not installed and
    /// `DESCRY_REQUIRE_S3` is not `1`. With `iam`, requests are checked against IAM
    /// (wrong credentials are refused), but moto's check then also refuses its own valid
    /// signatures on listings by prefix: the tests that list use a server without it.
    pub fn start(iam: bool) -> Option<S3Server> {
        let bin = venv().join("bin");
        if !bin.join("moto_server").is_file() {
            assert!(
                std::env::var("DESCRY_REQUIRE_S3").as_deref() != Ok("1"),
                "DESCRY_REQUIRE_S3=1 but no moto server in {}: run scripts/setup.sh --s3",
                bin.display()
            );
            eprintln!("skipped: no moto server in {} (scripts/setup.sh --s3 installs it)", bin.display());
            return None;
        }
        let port = TcpListener::bind("127.0.0.1:0").and_then(|l| l.local_addr()).map(|a| a.port()).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let log = std::fs::File::create(dir.path().join("moto.log")).unwrap();
        let mut cmd = Command::new(bin.join("moto_server"));
        cmd.args(["-H", "127.0.0.1", "-p", &port.to_string()]);
        if iam {
            // IAM checks from the fifth request on: the bootstrap's four go unchecked.
            cmd.env("INITIAL_NO_AUTH_ACTION_COUNT", "4");
        }
        let child =
            cmd.stdin(Stdio::null()).stdout(log.try_clone().unwrap()).stderr(log).spawn().expect("moto_server starts");
        let endpoint = format!("http://127.0.0.1:{port}");
        let mut server = S3Server {
            endpoint,
            bucket: "descry-test".into(),
            keys: (String::new(), String::new()),
            python: bin.join("python"),
            child,
            _dir: dir,
        };
        let start = Instant::now();
        while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
            let log = std::fs::read_to_string(server._dir.path().join("moto.log")).unwrap_or_default();
            assert!(start.elapsed() < Duration::from_secs(60), "moto did not start in 60 s:\n{log}");
            std::thread::sleep(Duration::from_millis(200));
        }
        let out = Command::new(&server.python)
            .args(["-c", BOOTSTRAP, &server.endpoint, &server.bucket])
            .env_remove("AWS_ENDPOINT_URL")
            .output()
            .expect("python starts");
        assert!(out.status.success(), "bootstrap failed: {}", String::from_utf8_lossy(&out.stderr));
        let text = String::from_utf8_lossy(&out.stdout);
        let mut words = text.split_whitespace();
        server.keys = (words.next().unwrap().to_string(), words.next().unwrap().to_string());
        Some(server)
    }

    /// The environment a descry process needs to use the server.
    pub fn env(&self) -> Vec<(&'static str, String)> {
        vec![
            ("AWS_ENDPOINT_URL", self.endpoint.clone()),
            ("AWS_ACCESS_KEY_ID", self.keys.0.clone()),
            ("AWS_SECRET_ACCESS_KEY", self.keys.1.clone()),
            ("AWS_REGION", "us-east-1".into()),
        ]
    }

    /// Runs a boto3 snippet with `s3` a client of the server (the bucket in `bucket`);
    /// returns its standard output.
    pub fn boto(&self, code: &str) -> String {
        let prelude = format!(
            "import boto3\ns3 = boto3.client('s3', endpoint_url='{}', region_name='us-east-1', aws_access_key_id='{}', aws_secret_access_key='{}')\nbucket = '{}'\n",
            self.endpoint, self.keys.0, self.keys.1, self.bucket
        );
        let out = Command::new(&self.python).args(["-c", &format!("{prelude}{code}")]).output().expect("python starts");
        assert!(out.status.success(), "boto3 failed: {}", String::from_utf8_lossy(&out.stderr));
        String::from_utf8_lossy(&out.stdout).into_owned()
    }
}

impl Drop for S3Server {
    fn drop(&mut self) {
        let _ = Command::new("kill").arg("-TERM").arg(self.child.id().to_string()).status();
        let start = Instant::now();
        while matches!(self.child.try_wait(), Ok(None)) && start.elapsed() < Duration::from_secs(10) {
            std::thread::sleep(Duration::from_millis(100));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
