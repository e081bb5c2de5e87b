//! Messages on stdout and stderr that never panic: a closed pipe (`refray compare … | head -c0`)
//! or a full device (`2>/dev/full`) loses the message, as with other command-line tools, while
//! the command still writes its files and returns its exit code. (`println!` and `eprintln!`
//! panic on a failed write.)

use std::io::Write;

/// Writes `args` and a newline to stdout, ignoring failure.
pub fn out(args: std::fmt::Arguments<'_>) {
    let mut stdout = std::io::stdout().lock();
    let _ = stdout
        .write_fmt(args)
        .and_then(|()| stdout.write_all(b"\n"));
    let _ = stdout.flush();
}

/// Writes `args` and a newline to stderr, ignoring failure.
pub fn err(args: std::fmt::Arguments<'_>) {
    let mut stderr = std::io::stderr().lock();
    let _ = stderr
        .write_fmt(args)
        .and_then(|()| stderr.write_all(b"\n"));
}

/// `println!` that ignores a closed or full stdout.
#[macro_export]
macro_rules! outln {
    ($($arg:tt)*) => { $crate::console::out(format_args!($($arg)*)) };
}

/// `eprintln!` that ignores a closed or full stderr.
#[macro_export]
macro_rules! errln {
    ($($arg:tt)*) => { $crate::console::err(format_args!($($arg)*)) };
}
