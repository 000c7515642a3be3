//! The node cache's remote tier (`--cache-remote s3://…`) against a local S3 server
//! (moto, on 127.0.0.1): a wiped local cache loads every node from the remote, a corrupted
//! remote entry is recomputed to the same numbers and repaired, two runs at once store the
//! same keys, a large value goes up in parts, `descry cache push|pull` move entries, and
//! unusable remotes are refused before anything runs.

mod common;

use std::path::Path;
use std::process::{Command, Output};

use common::s3::S3Server;

const GRAPH: &str = "version: 1\nname: tiny-remote\nnodes:\n  video: {op: source.render, params: {size: [48, 36], frames: 4, seed: 3}}\n  truth: {op: truth.matches, in: {coords: video.coords}, params: {pairs: random, count: 2, queries: 50}}\n  sift: {op: baseline.dense_sift, in: {frames: video.frames, matches: [truth.matches]}, params: {size: 2}}\n  eval: {op: eval.correspondence, in: {descriptors: sift.descriptors, matches: truth.matches, masks: video.masks}}\n";

/// `descry` with the server's environment, the local cache in `cache`, run in `dir`.
fn descry(s3: &S3Server, cache: &Path, dir: &Path) -> Command {
    let mut cmd = common::descry_cached(cache);
    cmd.envs(s3.env()).current_dir(dir);
    cmd
}

fn run(s3: &S3Server, cache: &Path, dir: &Path, out: &str, remote: &str) -> Output {
    let args = ["run", "g.yaml", "--out", out, "--no-progress", "--cache-remote", remote];
    descry(s3, cache, dir).args(args).output().unwrap()
}

/// node id → its `cache` field in run.json.
fn uses(run_dir: &Path) -> Vec<(String, String)> {
    let record = common::read_json(&run_dir.join("run.json"));
    let nodes = record["nodes"].as_array().unwrap().iter();
    nodes.map(|n| (n["id"].as_str().unwrap().to_string(), n["cache"].as_str().unwrap_or("-").to_string())).collect()
}

fn metrics(run_dir: &Path) -> serde_json::Value {
    common::read_json(&run_dir.join("nodes/eval/metrics.json"))
}

fn ok(out: &Output) -> String {
    let text = common::text(out);
    assert_eq!(out.status.code(), Some(0), "{text}");
    text
}

#[test]
fn a_wiped_local_cache_loads_from_the_remote_and_a_corrupt_remote_entry_is_recomputed() {
    let Some(s3) = S3Server::start(false) else { return };
    let tmp = tempfile::tempdir().unwrap();
    let (dir, cache) = (tmp.path(), tmp.path().join("cache"));
    std::fs::write(dir.join("g.yaml"), GRAPH).unwrap();
    let remote = format!("s3://{}/team/nodes", s3.bucket);

    ok(&run(&s3, &cache, dir, "r1", &remote));
    let stored: Vec<String> =
        uses(&dir.join("r1")).into_iter().filter(|(_, u)| u == "stored").map(|(id, _)| id).collect();
    assert_eq!(stored, ["video", "truth", "sift"], "{:?}", uses(&dir.join("r1")));
    let listing = s3.boto("for o in s3.list_objects_v2(Bucket=bucket)['Contents']: print(o['Key'])");
    assert!(listing.contains("team/nodes/descry-cache.json"), "{listing}");
    assert_eq!(listing.lines().filter(|l| l.ends_with("/entry.json")).count(), 3, "{listing}");

    // A new machine: nothing local, every cached node from the remote.
    std::fs::remove_dir_all(&cache).unwrap();
    let text = ok(&run(&s3, &cache, dir, "r2", &remote));
    assert!(text.contains("3 of 4 nodes from the cache"), "{text}");
    assert_eq!(metrics(&dir.join("r2")), metrics(&dir.join("r1")));

    // A damaged object: detected by its checksum, deleted there, recomputed, stored again.
    let frames = listing.lines().find(|l| l.ends_with("/frames.bin")).unwrap().to_string();
    s3.boto(&format!("s3.put_object(Bucket=bucket, Key='{frames}', Body=b'not the frames')"));
    std::fs::remove_dir_all(&cache).unwrap();
    let text = ok(&run(&s3, &cache, dir, "r3", &remote));
    assert!(text.contains("the remote cache's entry is corrupt") && text.contains("frames.bin"), "{text}");
    assert_eq!(uses(&dir.join("r3"))[0], ("video".to_string(), "stored".to_string()));
    assert_eq!(metrics(&dir.join("r3")), metrics(&dir.join("r1")), "the same numbers");
    std::fs::remove_dir_all(&cache).unwrap();
    let text = ok(&run(&s3, &cache, dir, "r4", &remote));
    assert!(text.contains("3 of 4 nodes from the cache"), "repaired: {text}");

    // `cache pull` fills an empty folder; `cache push` copies it to another prefix.
    let other = tmp.path().join("other-cache");
    let text = ok(&descry(&s3, &other, dir).args(["cache", "pull", "--cache-remote", &remote]).output().unwrap());
    assert!(text.contains("3 of 3 entries downloaded, 0 corrupt"), "{text}");
    let copy = format!("s3://{}/copy", s3.bucket);
    let text = ok(&descry(&s3, &other, dir).args(["cache", "push", "--cache-remote", &copy]).output().unwrap());
    assert!(text.contains("3 of 3 entries uploaded"), "{text}");
    let text = ok(&descry(&s3, &other, dir).args(["cache", "push", "--cache-remote", &copy]).output().unwrap());
    assert!(text.contains("0 of 3 entries uploaded"), "create-only: {text}");
}

#[test]
fn two_runs_at_once_store_the_same_keys_and_a_large_value_goes_up_in_parts() {
    let Some(s3) = S3Server::start(false) else { return };
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    // 400×300×3 bytes × 50 frames: an 18 MB frames output, above the multipart threshold.
    let big = GRAPH.replace("size: [48, 36], frames: 4", "size: [400, 300], frames: 50");
    std::fs::write(dir.join("g.yaml"), big).unwrap();
    let remote = format!("s3://{}/shared", s3.bucket);
    let args = ["run", "g.yaml", "--no-progress", "--cache-remote", &remote, "--only", "truth"];
    let spawn =
        |cache: &str, out: &str| descry(&s3, &dir.join(cache), dir).args(args).args(["--out", out]).spawn().unwrap();
    let (a, b) = (spawn("cache-a", "a"), spawn("cache-b", "b"));
    for child in [a, b] {
        let out = child.wait_with_output().unwrap();
        assert_eq!(out.status.code(), Some(0));
    }
    // Both stored the same entries, byte for byte.
    let entries = |cache: &str| -> Vec<(String, serde_json::Value)> {
        let mut found = Vec::new();
        for shard in std::fs::read_dir(dir.join(cache).join("entries")).unwrap().flatten() {
            for e in std::fs::read_dir(shard.path()).unwrap().flatten() {
                let meta = common::read_json(&e.path().join("entry.json"));
                let sums: Vec<_> = meta["outputs"].as_object().unwrap().values().map(|o| o["sha256"].clone()).collect();
                found.push((meta["key"].as_str().unwrap().to_string(), serde_json::Value::Array(sums)));
            }
        }
        found.sort_by(|x, y| x.0.cmp(&y.0));
        found
    };
    assert_eq!(entries("cache-a").len(), 2);
    assert_eq!(entries("cache-a"), entries("cache-b"));
    let etag = s3.boto(
        "import sys\nfor o in s3.list_objects_v2(Bucket=bucket, Prefix='shared/entries/')['Contents']:\n    \
         print(o['Key'], o['Size'], o['ETag'])",
    );
    let frames = etag.lines().find(|l| l.contains("/frames.bin")).unwrap_or_else(|| panic!("{etag}"));
    assert!(frames.split_whitespace().nth(2).unwrap().contains('-'), "a multipart ETag: {frames}");
    let text = ok(&descry(&s3, &dir.join("cache-c"), dir).args(args).args(["--out", "c"]).output().unwrap());
    assert!(text.contains("2 of 2 nodes from the cache"), "{text}");
}

#[test]
fn unusable_remotes_are_refused_before_anything_runs() {
    let Some(s3) = S3Server::start(true) else { return };
    let tmp = tempfile::tempdir().unwrap();
    let (dir, cache) = (tmp.path(), tmp.path().join("cache"));
    std::fs::write(dir.join("g.yaml"), GRAPH).unwrap();
    let good = format!("s3://{}/p", s3.bucket);
    let refused = |cmd: &mut Command, out: &str, want: &str| {
        let output = cmd.args(["--no-progress", "--out", out]).output().unwrap();
        let text = common::text(&output);
        assert_eq!(output.status.code(), Some(1), "{text}");
        assert!(text.contains(want), "wanted `{want}` in: {text}");
        assert!(!text.contains(&s3.keys.1), "the secret is never printed: {text}");
        assert!(!dir.join(out).exists(), "nothing ran: {text}");
    };
    // With IAM checks on, the right keys work …
    let text = ok(&run(&s3, &cache, dir, "fine", &good));
    assert!(text.contains("0 of 4 nodes from the cache"), "{text}");
    // … and wrong ones are refused.
    let mut wrong = descry(&s3, &cache, dir);
    wrong.args(["run", "g.yaml"]);
    wrong.env("AWS_SECRET_ACCESS_KEY", "not-the-secret").args(["--cache-remote", &good]);
    refused(&mut wrong, "w1", "refused the credentials for bucket `descry-test` (SignatureDoesNotMatch)");
    let mut unknown = descry(&s3, &cache, dir);
    unknown.args(["run", "g.yaml"]);
    unknown.env("AWS_ACCESS_KEY_ID", "AKIANOSUCHKEY000000").args(["--cache-remote", &good]);
    refused(&mut unknown, "w2", "refused the credentials");
    let mut bucket = descry(&s3, &cache, dir);
    bucket.args(["run", "g.yaml"]);
    bucket.args(["--cache-remote", "s3://no-such-bucket/p"]);
    refused(&mut bucket, "w3", "the bucket `no-such-bucket` does not exist at http://127.0.0.1:");
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let mut unreachable = descry(&s3, &cache, dir);
    unreachable.args(["run", "g.yaml"]);
    unreachable.env("AWS_ENDPOINT_URL", format!("http://127.0.0.1:{port}")).args(["--cache-remote", &good]);
    refused(&mut unreachable, "w4", &format!("cannot reach the S3 endpoint http://127.0.0.1:{port}"));
    s3.boto("s3.put_object(Bucket=bucket, Key='old/descry-cache.json', Body=b'{\"descry\": \"0.0.1\", \"format\": 0, \"codecs\": {}}')");
    let mut old = descry(&s3, &cache, dir);
    old.args(["run", "g.yaml"]);
    old.args(["--cache-remote", &format!("s3://{}/old", s3.bucket)]);
    refused(&mut old, "w5", "its entries were written by descry 0.0.1 in format 0; this descry reads format 1");
    let mut none = descry(&s3, &cache, dir);
    none.args(["run", "g.yaml"]);
    none.env_remove("AWS_ACCESS_KEY_ID")
        .env_remove("AWS_SECRET_ACCESS_KEY")
        .env("HOME", dir)
        .args(["--cache-remote", &good]);
    refused(&mut none, "w6", "no AWS credentials: set AWS_ACCESS_KEY_ID and AWS_SECRET_ACCESS_KEY");
}
