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
    let e = text(&o.stderr);
    assert!(
        e.contains("warning: --amplitude 5: control heights up to ±500 %"),
        "{e}"
    );
    assert!(e.contains("the planted feet's heights span"), "{e}");
    let o = run(&[
        "terrain",
        p.to_str().unwrap(),
        "-o",
        b.to_str().unwrap(),
        "--force",
    ]);
    assert!(!text(&o.stderr).contains("warning:"), "{}", text(&o.stderr));
}

/// Exit statuses (#20, in the README): 2 when the command line is wrong
/// (clap's own checks and the commands' checks of option values), 1 when
/// an input is invalid, an output would be replaced without --force, or a
/// run fails; nothing is written either way.
#[test]
fn usage_errors_exit_2_and_failures_exit_1() {
    let d = scratch("exit-codes");
    let (p, _) = walk(&d);
    let p = p.to_str().unwrap();
    let out = d.join("o.bvh");
    let o_ = out.to_str().unwrap();
    let usage: &[(&[&str], &str)] = &[
        (
            &["terrain", p, "-o", o_, "--no-such-option"],
            "--no-such-option",
        ),
        (
            &["terrain", p, "-o", o_, "--amplitude", "-1"],
            "--amplitude -1",
        ),
        (&["terrain", p, "-o", o_, "--spacing", "0"], "--spacing 0"),
        (&["retarget", p, "-o", o_, "--scale", "tail=2"], "tail"),
        (
            &[
                "retarget",
                p,
                "-o",
                o_,
                "--scale",
                "legs=1.2",
                "--pin-hands",
                "up:1..2",
            ],
            "up",
        ),
        (&["morph", p, "-o", o_, "--keys", "legs=0:x"], "legs=0:x"),
        (&["terrain", p, "-o", "-", "--json"], "--json"),
        (&["example", "-o", o_, "--fps", "0"], "--fps 0"),
        (
            &["render", p, "-o", "x.png", "--view", "sideways"],
            "--view",
        ),
        (&["export", p, "x.glb", "--unit", "furlong"], "furlong"),
    ];
    for (args, needle) in usage {
        let o = run(args);
        let e = text(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {e}");
        assert!(
            e.lines()
                .any(|l| l.starts_with("error:") && l.contains(needle)),
            "{args:?}: no error line naming {needle}: {e}"
        );
        assert!(
            !e.contains('\u{1}'),
            "{args:?}: the usage marker leaked: {e:?}"
        );
        assert!(!out.exists(), "{args:?} wrote its output");
    }
    // Invalid input and refused outputs: 1.
    let broken = d.join("broken.bvh");
    std::fs::write(&broken, "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0\n").unwrap();
    let o = run(&["terrain", broken.to_str().unwrap(), "-o", o_]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o.stderr));
    assert!(
        text(&o.stderr).contains("broken.bvh:5:1: unexpected end of file"),
        "{}",
        text(&o.stderr)
    );
    std::fs::write(&out, "keep").unwrap();
    let o = run(&["terrain", p, "-o", o_]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o.stderr));
    assert!(text(&o.stderr).contains("--force"), "{}", text(&o.stderr));
    assert_eq!(std::fs::read(&out).unwrap(), b"keep");
}

/// `--strict` makes warnings errors: a 6-number OFFSET line is read with a
/// warning (naming the line), and refused under --strict; a terrain
/// steeper than half the height likewise. Nothing is written.
#[test]
fn strict_makes_warnings_errors() {
    let d = scratch("strict");
    let (p, bytes) = walk(&d);
    let text6 = String::from_utf8(bytes).unwrap();
    let at = text6.find("OFFSET").unwrap();
    let eol = at + text6[at..].find('\n').unwrap();
    let six = format!("{} 0 0 0{}", &text6[..eol], &text6[eol..]);
    let line = text6[..at].matches('\n').count() + 1;
    let p6 = d.join("six.bvh");
    std::fs::write(&p6, six).unwrap();
    let out = d.join("o.bvh");
    let (p6s, os) = (p6.to_str().unwrap(), out.to_str().unwrap());
    let o = run(&["convert", p6s, os]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let e = text(&o.stderr);
    assert!(
        e.contains(&format!("six.bvh:{line}")) && e.contains("warning"),
        "{e}"
    );
    std::fs::remove_file(&out).unwrap();
    let o = run(&["convert", p6s, os, "--strict"]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o.stderr));
    let e = text(&o.stderr);
    assert!(
        e.contains("--strict") && e.contains(&format!("six.bvh:{line}")),
        "{e}"
    );
    assert!(!out.exists());
    let o = run(&[
        "terrain",
        p.to_str().unwrap(),
        "-o",
        os,
        "--amplitude",
        "0.8",
        "--strict",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o.stderr));
    assert!(
        text(&o.stderr).contains("--amplitude 0.8"),
        "{}",
        text(&o.stderr)
    );
    assert!(!out.exists());
}

/// Shell completions and manual pages come from the command line's own
/// definition: every command and its options are in them.
#[test]
fn completions_and_man_pages_cover_every_command() {
    let d = scratch("shell");
    for shell in ["bash", "zsh", "fish", "elvish", "powershell"] {
        let o = run(&["completions", shell]);
        assert!(o.status.success(), "{shell}: {}", text(&o.stderr));
        let t = text(&o.stdout);
        for word in ["retarget", "terrain", "robot", "humanoid", "strict"] {
            assert!(t.contains(word), "{shell} completions lack {word}");
        }
        if shell == "bash" {
            let f = d.join("spacetime.bash");
            std::fs::write(&f, &o.stdout).unwrap();
            let b = std::process::Command::new("bash")
                .args(["-n", f.to_str().unwrap()])
                .output()
                .unwrap();
            assert!(b.status.success(), "bash -n: {}", text(&b.stderr));
        }
    }
    let o = run(&["completions", "tcsh"]);
    assert_eq!(o.status.code(), Some(2));
    let o = run(&["man"]);
    assert!(o.status.success());
    assert!(
        text(&o.stdout).contains(".TH spacetime 1"),
        "{}",
        text(&o.stdout)
    );
    let dir = d.join("man");
    let o = run(&["man", "--dir", dir.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    for (cmd, option) in [
        ("terrain", "amplitude"),
        ("retarget", "target\\-humanoid"),
        ("robot", "urdf"),
        ("export", "unit"),
    ] {
        let page = std::fs::read_to_string(dir.join(format!("spacetime-{cmd}.1"))).unwrap();
        assert!(page.contains(option), "spacetime-{cmd}.1 lacks {option}");
    }
}
