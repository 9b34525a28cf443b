//! Command-line conventions (#20). Pipes: `-` is standard input for an
//! input and standard output for an output, `/dev/stdout` is written
//! without `--force` whatever the shell made of it, messages go to
//! standard error, and a reader that stops early ends the run quietly.
//! Messages that name what is wrong.
#![allow(clippy::unwrap_used)] // tests may unwrap: a failure is the report

mod common;

use std::io::{Read, Write};
use std::process::Stdio;

use common::{bin, run, scratch, text};

/// The example walk as BVH text.
fn walk(d: &std::path::Path) -> (std::path::PathBuf, Vec<u8>) {
    let p = d.join("walk.bvh");
    let o = run(&["example", "-o", p.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let bytes = std::fs::read(&p).unwrap();
    (p, bytes)
}

/// Runs the binary with `args`, `input` on its standard input.
fn piped(args: &[&str], input: &[u8]) -> std::process::Output {
    let mut child = bin()
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let input = input.to_vec();
    let writer = std::thread::spawn(move || {
        let _ = stdin.write_all(&input);
    });
    let out = child.wait_with_output().unwrap();
    writer.join().unwrap();
    out
}

#[test]
fn dash_reads_standard_input_and_writes_standard_output() {
    let d = scratch("pipes-dash");
    let (p, bytes) = walk(&d);
    // info -: the clip from standard input.
    let o = piped(&["info", "-"], &bytes);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(
        text(&o.stdout).contains("frames:    265"),
        "{}",
        text(&o.stdout)
    );
    assert!(text(&o.stdout).contains("<standard input>"));
    // convert IN -: the BVH on standard output, no file named '-'.
    let o = run(&["convert", p.to_str().unwrap(), "-"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(!std::path::Path::new("-").exists());
    let file = d.join("c.bvh");
    assert!(
        run(&["convert", p.to_str().unwrap(), file.to_str().unwrap()])
            .status
            .success()
    );
    assert_eq!(o.stdout, std::fs::read(&file).unwrap());
    // retarget - … -o -: standard input to standard output, the report on
    // standard error; the output reads back as the same clip a file gets.
    let o = piped(&["retarget", "-", "--scale", "legs=1.2", "-o", "-"], &bytes);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(
        o.stdout.starts_with(b"HIERARCHY"),
        "{}",
        text(&o.stdout[..80.min(o.stdout.len())])
    );
    assert!(
        text(&o.stderr).contains("level"),
        "the fit report goes to standard error"
    );
    let f = d.join("r.bvh");
    let r = run(&[
        "retarget",
        p.to_str().unwrap(),
        "--scale",
        "legs=1.2",
        "-o",
        f.to_str().unwrap(),
    ]);
    assert!(r.status.success());
    assert_eq!(o.stdout, std::fs::read(&f).unwrap());
    // --json and -o - would share standard output: refused, nothing written.
    let o = piped(
        &["retarget", "-", "--scale", "legs=1.2", "-o", "-", "--json"],
        &bytes,
    );
    assert!(!o.status.success());
    assert!(
        text(&o.stderr).contains("both write to standard output"),
        "{}",
        text(&o.stderr)
    );
    assert!(o.stdout.is_empty());
}

#[test]
fn dev_stdout_is_written_whatever_it_is() {
    let d = scratch("pipes-devstdout");
    let (p, _) = walk(&d);
    let expect = d.join("c.bvh");
    assert!(
        run(&["convert", p.to_str().unwrap(), expect.to_str().unwrap()])
            .status
            .success()
    );
    // Redirected to a file the shell made (`> file`): no --force needed.
    let target = d.join("redirected.bvh");
    let o = bin()
        .args(["convert", p.to_str().unwrap(), "/dev/stdout"])
        .stdout(std::fs::File::create(&target).unwrap())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(
        std::fs::read(&target).unwrap(),
        std::fs::read(&expect).unwrap()
    );
    // A pipe (`| wc -c`).
    let o = run(&["convert", p.to_str().unwrap(), "/dev/stdout"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(o.stdout, std::fs::read(&expect).unwrap());
}

#[test]
fn a_reader_that_stops_early_ends_the_run_quietly() {
    let d = scratch("pipes-epipe");
    let (p, _) = walk(&d);
    // positions prints a long CSV; its reader reads a line and goes.
    let mut child = bin()
        .args(["positions", p.to_str().unwrap()])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut out = child.stdout.take().unwrap();
    let mut first = [0u8; 16];
    out.read_exact(&mut first).unwrap();
    drop(out);
    let o = child.wait_with_output().unwrap();
    let err = text(&o.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert!(!err.contains("error"), "{err}");
    assert_eq!(o.status.code(), Some(141), "{err}");
}

/// Messages that said the wrong thing (#20): the retarget's missing
/// character names both ways to give one, a negative seed is a seed, and
/// a terrain steeper than a walk says so.
#[test]
fn messages_say_what_is_wrong() {
    let d = scratch("messages");
    let (p, _) = walk(&d);
    let out = d.join("o.bvh");
    let o = run(&["retarget", p.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let e = text(&o.stderr);
    assert!(e.contains("--target") && e.contains("--scale"), "{e}");
    // --seed -3 is the seed 2^64 − 3.
    let a = d.join("a.bvh");
    let b = d.join("b.bvh");
    let o = run(&[
        "terrain",
        p.to_str().unwrap(),
        "--seed",
        "-3",
        "-o",
        a.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let o = run(&[
        "terrain",
        p.to_str().unwrap(),
        "--seed",
        "18446744073709551613",
        "-o",
        b.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    let o = run(&[
        "terrain",
        p.to_str().unwrap(),
        "--seed",
        "x",
        "-o",
        b.to_str().unwrap(),
        "--force",
    ]);
    assert!(
        text(&o.stderr).contains("'x' is not an integer seed"),
        "{}",
        text(&o.stderr)
    );
    // A terrain five times the default amplitude warns; the default does not.
    let o = run(&[
        "terrain",
        p.to_str().unwrap(),
        "--amplitude",
        "5",
        "-o",
        b.to_str().unwrap(),
        "--force",
    ]);
    assert!(
        text(&o.stderr).contains("warning: the planted feet's heights span"),
        "{}",
        text(&o.stderr)
    );
    let o = run(&[
        "terrain",
        p.to_str().unwrap(),
        "-o",
        b.to_str().unwrap(),
        "--force",
    ]);
    assert!(!text(&o.stderr).contains("warning:"), "{}", text(&o.stderr));
}
