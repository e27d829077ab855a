//! A seeded mutation fuzz of the scene parser and builder: every scene under `scenes/` is
//! mutated as a careless or hostile user would (deleted keys; zero, negative, huge, tiny and
//! non-finite numbers; wrong types; wrong vector lengths; unknown enum values; duplicated
//! tables and bodies) and `firn info` runs on each variant, under a 1 GiB address-space limit
//! and a 60 s timeout, with a 256 MiB memory budget. Every variant must end with exit status 0
//! or 1; a refusal must name the scene file and a field; no panic, no abort, no hang.
//!
//! The cases come from proptest's generator with a fixed seed, so a run is reproducible; a
//! failure prints the mutated scene. `FIRN_FUZZ_CASES` sets the number of variants (default
//! 1000, about 10 s on 2 cores).

mod common;

use proptest::prelude::*;
use proptest::strategy::ValueTree;
use proptest::test_runner::{Config, RngSeed, TestRunner};
use std::path::{Path, PathBuf};
use toml::Value;

/// One mutation of one scene.
#[derive(Clone, Debug)]
struct Case {
    scene: usize,
    /// Which mutation.
    kind: u8,
    /// Which key or element it hits (modulo the scene's count).
    at: u32,
    /// Which replacement value (modulo the kind's choices).
    pick: u32,
    /// A second mutation on top, sometimes.
    then: Option<(u8, u32, u32)>,
}

const KINDS: u8 = 10;

fn case() -> impl Strategy<Value = Case> {
    (
        0usize..64,
        0..KINDS,
        any::<u32>(),
        any::<u32>(),
        proptest::option::weighted(0.3, (0..KINDS, any::<u32>(), any::<u32>())),
    )
        .prop_map(|(scene, kind, at, pick, then)| Case {
            scene,
            kind,
            at,
            pick,
            then,
        })
}

/// Paths to every value: table keys and array indices, outermost first.
fn paths(v: &Value, prefix: &mut Vec<PathStep>, out: &mut Vec<Vec<PathStep>>) {
    match v {
        Value::Table(t) => {
            for (k, x) in t {
                prefix.push(PathStep::Key(k.clone()));
                out.push(prefix.clone());
                paths(x, prefix, out);
                prefix.pop();
            }
        }
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                prefix.push(PathStep::Index(i));
                out.push(prefix.clone());
                paths(x, prefix, out);
                prefix.pop();
            }
        }
        _ => {}
    }
}

#[derive(Clone, Debug)]
enum PathStep {
    Key(String),
    Index(usize),
}

/// The container holding the value at `path`, and the last step.
fn parent<'a>(root: &'a mut Value, path: &[PathStep]) -> Option<(&'a mut Value, PathStep)> {
    let (last, init) = path.split_last()?;
    let mut v = root;
    for s in init {
        v = match s {
            PathStep::Key(k) => v.get_mut(k.as_str())?,
            PathStep::Index(i) => v.get_mut(*i)?,
        };
    }
    Some((v, last.clone()))
}

fn slot<'a>(container: &'a mut Value, step: &PathStep) -> Option<&'a mut Value> {
    match step {
        PathStep::Key(k) => container.get_mut(k.as_str()),
        PathStep::Index(i) => container.get_mut(*i),
    }
}

const NUMBERS: [f64; 12] = [
    0.0,
    -1.0,
    -1e30,
    1e30,
    1e300,
    1e-30,
    1e-300,
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    3.4e38,
    1e9,
];
const INTEGERS: [i64; 7] = [0, -1, i64::MAX, i64::MIN, 1 << 40, 1_000_000_000, 3];

/// Apply mutation `kind` at `at` with choice `pick`; returns the TOML text (some mutations
/// work on the text: duplicated tables are not representable as a value).
fn mutate(root: &mut Value, kind: u8, at: u32, pick: u32) -> Option<String> {
    let mut all = Vec::new();
    paths(root, &mut Vec::new(), &mut all);
    if all.is_empty() {
        return None;
    }
    let path = all[at as usize % all.len()].clone();
    let (container, step) = parent(root, &path)?;
    let p = pick as usize;
    match kind {
        // Delete a key (or an array element).
        0 => match (&mut *container, &step) {
            (Value::Table(t), PathStep::Key(k)) => {
                t.remove(k);
            }
            (Value::Array(a), PathStep::Index(i)) => {
                a.remove(*i);
            }
            _ => {}
        },
        // A special number where a number was (floats) or any value (integers).
        1 | 2 => {
            let v = slot(container, &step)?;
            *v = match v {
                Value::Integer(_) => Value::Integer(INTEGERS[p % INTEGERS.len()]),
                _ if kind == 1 => Value::Float(NUMBERS[p % NUMBERS.len()]),
                Value::Float(_) => Value::Float(NUMBERS[p % NUMBERS.len()]),
                _ => Value::Integer(INTEGERS[p % INTEGERS.len()]),
            };
        }
        // Scale a number by a huge or tiny factor.
        3 => {
            let v = slot(container, &step)?;
            let f = [1e-12, 1e-6, 1e6, 1e12, -1.0][p % 5];
            match v {
                Value::Float(x) => *x *= f,
                Value::Integer(i) => *i = (*i as f64 * f).clamp(-9e18, 9e18) as i64,
                Value::Array(a) => a.iter_mut().for_each(|x| {
                    if let Value::Float(y) = x {
                        *y *= f
                    }
                }),
                _ => {}
            }
        }
        // A value of the wrong type.
        4 => {
            let v = slot(container, &step)?;
            *v = match p % 5 {
                0 => Value::String("x".into()),
                1 => Value::Boolean(true),
                2 => Value::Array(vec![]),
                3 => Value::Table(Default::default()),
                _ => Value::Array(vec![Value::String("a".into()); 3]),
            };
        }
        // A vector one longer or one shorter, or very long.
        5 => {
            let v = slot(container, &step)?;
            if let Value::Array(a) = v {
                match p % 3 {
                    0 => {
                        a.pop();
                    }
                    1 => a.push(a.first().cloned().unwrap_or(Value::Float(0.5))),
                    _ => {
                        let x = a.first().cloned().unwrap_or(Value::Float(0.5));
                        a.resize(10_000, x);
                    }
                }
            }
        }
        // An unknown enum value, or an empty or huge string.
        6 => {
            let v = slot(container, &step)?;
            if let Value::String(s) = v {
                *s = match p % 4 {
                    0 => "bogus".into(),
                    1 => String::new(),
                    2 => s.to_uppercase(),
                    _ => "/dev/zero".into(),
                };
            }
        }
        // Duplicate a `[[body]]`, `[[emitter]]` or `[[collider]]` entry (same name).
        7 => {
            for key in ["body", "emitter", "collider"] {
                if let Some(Value::Array(a)) = root.get_mut(key)
                    && let Some(x) = a.get(p % a.len().max(1)).cloned()
                {
                    a.push(x);
                    break;
                }
            }
        }
        // Duplicate a table header in the text.
        8 => {
            let text = toml::to_string(root).ok()?;
            let header = ["[domain]", "[sim]", "[output]"][p % 3];
            return Some(format!("{text}\n{header}\ndx = 0.1\n"));
        }
        // An unknown key next to a real one.
        _ => {
            if let Value::Table(t) = container {
                t.insert("bogus_key".into(), Value::Float(1.0));
            }
        }
    }
    None
}

/// The scenes under `scenes/`, in a fixed order.
fn scenes() -> Vec<(PathBuf, String)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let mut v: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    v.sort();
    v.into_iter()
        .map(|p| {
            let text = std::fs::read_to_string(&p).unwrap();
            (p, text)
        })
        .collect()
}

/// What one variant did.
enum Outcome {
    Ok,
    Refused,
    Bad(String),
}

fn run_case(dir: &Path, n: usize, text: &str) -> Outcome {
    let path = dir.join(format!("case_{n:04}.toml"));
    std::fs::write(&path, text).unwrap();
    let bin = env!("CARGO_BIN_EXE_firn");
    let o = std::process::Command::new("sh")
        .arg("-c")
        .arg(format!(
            "ulimit -v 1048576 && exec timeout 60 '{bin}' info '{}' --max-memory 256MiB",
            path.display()
        ))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    let outcome = match o.status.code() {
        Some(0) => Outcome::Ok,
        Some(1) => {
            let names_file = err.contains(&path.display().to_string());
            let names_field = err.contains('`') || err.contains("field") || err.contains("key");
            if err.starts_with("error: ") && names_file && names_field {
                Outcome::Refused
            } else {
                Outcome::Bad(format!("refusal without file or field: {err}"))
            }
        }
        Some(124) => Outcome::Bad("timed out after 60 s".into()),
        other => Outcome::Bad(format!("exit {other:?} (panic or abort): {err}")),
    };
    if matches!(outcome, Outcome::Ok | Outcome::Refused) {
        let _ = std::fs::remove_file(&path);
    }
    outcome
}

#[test]
fn mutated_scenes_never_panic_abort_or_hang_and_every_refusal_names_its_field() {
    let cases: usize = std::env::var("FIRN_FUZZ_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1000);
    let scenes = scenes();
    let dir = common::tempdir("fuzz");
    // Meshes are named relative to the scene.
    std::os::unix::fs::symlink(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/meshes"),
        dir.join("meshes"),
    )
    .unwrap();
    let config = Config {
        rng_seed: RngSeed::Fixed(0x5CE4E),
        ..Config::default()
    };
    let mut runner = TestRunner::new(config);
    let strategy = case();
    let texts: Vec<String> = (0..cases)
        .map(|_| {
            let c = strategy.new_tree(&mut runner).unwrap().current();
            let (_, src) = &scenes[c.scene % scenes.len()];
            let mut v: Value = toml::from_str(src).unwrap();
            let mut text = mutate(&mut v, c.kind, c.at, c.pick);
            if let (None, Some((k, a, p))) = (&text, c.then) {
                text = mutate(&mut v, k, a, p);
            }
            text.unwrap_or_else(|| toml::to_string(&v).unwrap())
        })
        .collect();
    let next = std::sync::atomic::AtomicUsize::new(0);
    let results: Vec<(usize, Outcome)> = std::thread::scope(|s| {
        let workers: Vec<_> = (0..2)
            .map(|_| {
                s.spawn(|| {
                    let mut out = Vec::new();
                    loop {
                        let n = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        let Some(text) = texts.get(n) else { break };
                        out.push((n, run_case(&dir, n, text)));
                    }
                    out
                })
            })
            .collect();
        workers
            .into_iter()
            .flat_map(|w| w.join().unwrap())
            .collect()
    });
    let (mut ok, mut refused, mut bad) = (0, 0, Vec::new());
    for (n, r) in results {
        match r {
            Outcome::Ok => ok += 1,
            Outcome::Refused => refused += 1,
            Outcome::Bad(why) => bad.push(format!("case {n}: {why}\n--- scene:\n{}", texts[n])),
        }
    }
    eprintln!(
        "{cases} variants: {ok} accepted, {refused} refused, {} bad",
        bad.len()
    );
    assert!(bad.is_empty(), "{}", bad.join("\n\n"));
    // The mutations bite: most variants are refused, some still run.
    assert!(
        refused > cases / 3 && ok > 0,
        "{ok} accepted, {refused} refused"
    );
}
